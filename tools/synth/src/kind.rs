//! Semantic kinds of the renderer and their ids in both label spaces, in one table.

use s3m_core::classes::{CITYSCAPES_LABELS, VKITTI2};

/// What a pixel shows. Finer than vKITTI2 (sidewalk) and than Cityscapes (car vs. van).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    Sky,
    Road,
    Sidewalk,
    Terrain,
    Building,
    Car,
    Van,
    Truck,
    Pole,
    TrafficSign,
    TrafficLight,
    Tree,
    Vegetation,
    GuardRail,
    Misc,
    /// The objects and backdrops of "things" scenes: no class, ignored in training.
    Unlabeled,
}

/// Kind, vKITTI2 id, Cityscapes label id; rows in the order of [`Kind`]'s variants.
const LABELS: [(Kind, u8, u8); 16] = [
    (Kind::Sky, vkitti2("Sky"), cityscapes("sky")),
    (Kind::Road, vkitti2("Road"), cityscapes("road")),
    // vKITTI2 has no sidewalk class: its sidewalks are Terrain.
    (Kind::Sidewalk, vkitti2("Terrain"), cityscapes("sidewalk")),
    (Kind::Terrain, vkitti2("Terrain"), cityscapes("terrain")),
    (Kind::Building, vkitti2("Building"), cityscapes("building")),
    (Kind::Car, vkitti2("Car"), cityscapes("car")),
    // Cityscapes has no van class: vans are cars.
    (Kind::Van, vkitti2("Van"), cityscapes("car")),
    (Kind::Truck, vkitti2("Truck"), cityscapes("truck")),
    (Kind::Pole, vkitti2("Pole"), cityscapes("pole")),
    (
        Kind::TrafficSign,
        vkitti2("TrafficSign"),
        cityscapes("traffic sign"),
    ),
    (
        Kind::TrafficLight,
        vkitti2("TrafficLight"),
        cityscapes("traffic light"),
    ),
    // Cityscapes labels trees and low vegetation alike.
    (Kind::Tree, vkitti2("Tree"), cityscapes("vegetation")),
    (
        Kind::Vegetation,
        vkitti2("Vegetation"),
        cityscapes("vegetation"),
    ),
    (
        Kind::GuardRail,
        vkitti2("GuardRail"),
        cityscapes("guard rail"),
    ),
    (Kind::Misc, vkitti2("Misc"), cityscapes("static")),
    (
        Kind::Unlabeled,
        vkitti2("Undefined"),
        cityscapes("unlabeled"),
    ),
];

// The table is indexed by `Kind as usize`; checked when compiling.
const _: () = {
    let mut i = 0;
    while i < LABELS.len() {
        assert!(LABELS[i].0 as usize == i, "LABELS rows out of Kind order");
        i += 1;
    }
};

impl Kind {
    /// Id in [`VKITTI2`] (index into its table).
    pub fn vkitti2_id(self) -> u8 {
        LABELS[self as usize].1
    }

    /// Cityscapes label id (as KITTI's `semantic/` images store it).
    pub fn cityscapes_id(self) -> u8 {
        LABELS[self as usize].2
    }
}

const fn same(a: &str, b: &str) -> bool {
    let (a, b) = (a.as_bytes(), b.as_bytes());
    if a.len() != b.len() {
        return false;
    }
    let mut i = 0;
    while i < a.len() {
        if a[i] != b[i] {
            return false;
        }
        i += 1;
    }
    true
}

/// Id of the vKITTI2 class called `name`; a typo fails the build.
const fn vkitti2(name: &str) -> u8 {
    let mut i = 0;
    while i < VKITTI2.len() {
        if same(VKITTI2[i].name, name) {
            return i as u8;
        }
        i += 1;
    }
    panic!("no such vKITTI2 class")
}

/// Id of the Cityscapes label called `name`; a typo fails the build.
const fn cityscapes(name: &str) -> u8 {
    let mut i = 0;
    while i < CITYSCAPES_LABELS.len() {
        if same(CITYSCAPES_LABELS[i].name, name) {
            return CITYSCAPES_LABELS[i].id;
        }
        i += 1;
    }
    panic!("no such Cityscapes label")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ids_are_the_documented_ones() {
        let cs = [
            (Kind::Road, 7),
            (Kind::Sidewalk, 8),
            (Kind::Terrain, 22),
            (Kind::Building, 11),
            (Kind::Tree, 21),
            (Kind::Vegetation, 21),
            (Kind::Sky, 23),
            (Kind::GuardRail, 14),
            (Kind::TrafficSign, 20),
            (Kind::TrafficLight, 19),
            (Kind::Pole, 17),
            (Kind::Misc, 4),
            (Kind::Car, 26),
            (Kind::Van, 26),
            (Kind::Truck, 27),
            (Kind::Unlabeled, 0),
        ];
        for (kind, id) in cs {
            assert_eq!(kind.cityscapes_id(), id, "{kind:?}");
        }
        assert_eq!(
            VKITTI2[Kind::Sidewalk.vkitti2_id() as usize].name,
            "Terrain"
        );
        assert_eq!(Kind::Road.vkitti2_id(), 5);
        assert_eq!(Kind::Van.vkitti2_id(), 13);
    }
}
