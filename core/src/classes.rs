//! Label spaces of the datasets S3M-Net is trained on.
//!
//! One table per dataset, used by the synthetic renderer, the dataset readers, the exporter
//! (class names and colours in the weight file) and the pictures of `s3m infer`.
//!
//! The tables are plain arrays, not `heapless::Vec`s: each has a length fixed by
//! its dataset, known at compile time and part of its type (`[Class; 15]`, `[Class; 19]`), and
//! [`CITYSCAPES_TRAIN`] is computed from [`CITYSCAPES_LABELS`] in a `const` block, where
//! `heapless::Vec::push` (not a `const fn`) cannot run. A length field would add nothing but
//! a run-time bound. The core does not read the `classes`/`class_colors` metadata of a
//! weight file (only requires it); host tools do, with serde_json.

/// Label value that marks a pixel without a usable class (excluded from losses and metrics).
pub const IGNORE: u8 = 255;

/// A class of a label space: its name and the colour it is drawn in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Class {
    pub name: &'static str,
    pub color: [u8; 3],
}

const fn c(name: &'static str, r: u8, g: u8, b: u8) -> Class {
    Class {
        name,
        color: [r, g, b],
    }
}

/// Virtual KITTI 2 classes in the order of its `colors.txt`; the id of a class is its index.
/// The network has one output per entry (decision 4); `Undefined` is mapped to [`IGNORE`] by
/// the reader, so it is never a training target.
pub const VKITTI2: [Class; 15] = [
    c("Terrain", 210, 0, 200),
    c("Sky", 90, 200, 255),
    c("Tree", 0, 199, 0),
    c("Vegetation", 90, 240, 0),
    c("Building", 140, 140, 140),
    c("Road", 100, 60, 100),
    c("GuardRail", 250, 100, 255),
    c("TrafficSign", 255, 255, 0),
    c("TrafficLight", 200, 200, 0),
    c("Pole", 255, 130, 0),
    c("Misc", 80, 80, 80),
    c("Truck", 160, 60, 60),
    c("Car", 255, 127, 80),
    c("Van", 0, 139, 139),
    c("Undefined", 0, 0, 0),
];

/// Id of `Undefined` in [`VKITTI2`].
pub const VKITTI2_UNDEFINED: u8 = 14;

/// A Cityscapes label as KITTI's `semantic/` images store it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CityscapesLabel {
    pub id: u8,
    pub name: &'static str,
    /// Train id (0..19) or [`IGNORE`].
    pub train_id: u8,
    pub color: [u8; 3],
}

const fn l(id: u8, name: &'static str, train_id: u8, r: u8, g: u8, b: u8) -> CityscapesLabel {
    CityscapesLabel {
        id,
        name,
        train_id,
        color: [r, g, b],
    }
}

const X: u8 = IGNORE;

/// The 34 Cityscapes label ids 0..=33, indexed by id.
pub const CITYSCAPES_LABELS: [CityscapesLabel; 34] = [
    l(0, "unlabeled", X, 0, 0, 0),
    l(1, "ego vehicle", X, 0, 0, 0),
    l(2, "rectification border", X, 0, 0, 0),
    l(3, "out of roi", X, 0, 0, 0),
    l(4, "static", X, 0, 0, 0),
    l(5, "dynamic", X, 111, 74, 0),
    l(6, "ground", X, 81, 0, 81),
    l(7, "road", 0, 128, 64, 128),
    l(8, "sidewalk", 1, 244, 35, 232),
    l(9, "parking", X, 250, 170, 160),
    l(10, "rail track", X, 230, 150, 140),
    l(11, "building", 2, 70, 70, 70),
    l(12, "wall", 3, 102, 102, 156),
    l(13, "fence", 4, 190, 153, 153),
    l(14, "guard rail", X, 180, 165, 180),
    l(15, "bridge", X, 150, 100, 100),
    l(16, "tunnel", X, 150, 120, 90),
    l(17, "pole", 5, 153, 153, 153),
    l(18, "polegroup", X, 153, 153, 153),
    l(19, "traffic light", 6, 250, 170, 30),
    l(20, "traffic sign", 7, 220, 220, 0),
    l(21, "vegetation", 8, 107, 142, 35),
    l(22, "terrain", 9, 152, 251, 152),
    l(23, "sky", 10, 70, 130, 180),
    l(24, "person", 11, 220, 20, 60),
    l(25, "rider", 12, 255, 0, 0),
    l(26, "car", 13, 0, 0, 142),
    l(27, "truck", 14, 0, 0, 70),
    l(28, "bus", 15, 0, 60, 100),
    l(29, "caravan", X, 0, 0, 90),
    l(30, "trailer", X, 0, 0, 110),
    l(31, "train", 16, 0, 80, 100),
    l(32, "motorcycle", 17, 0, 0, 230),
    l(33, "bicycle", 18, 119, 11, 32),
];

/// The 19 Cityscapes train classes (the network's outputs on KITTI), indexed by train id.
pub const CITYSCAPES_TRAIN: [Class; 19] = {
    let mut out = [c("", 0, 0, 0); 19];
    // Slice patterns: const fns have no iterators, and indexing could panic.
    let mut rest: &[CityscapesLabel] = &CITYSCAPES_LABELS;
    while let [label, tail @ ..] = rest {
        if let Some(slot) = out.split_at_mut_checked(label.train_id as usize)
            && let [slot, ..] = slot.1
        {
            *slot = Class {
                name: label.name,
                color: label.color,
            };
        }
        rest = tail;
    }
    out
};

/// Train id of a Cityscapes label id; unknown ids (and ids without a train id) are [`IGNORE`].
pub const fn cityscapes_train_id(label_id: u8) -> u8 {
    match CITYSCAPES_LABELS.split_at_checked(label_id as usize) {
        Some((_, [label, ..])) => label.train_id,
        _ => IGNORE,
    }
}

/// Label id of a Cityscapes train id (the inverse of [`cityscapes_train_id`]); `None` for ignore.
pub const fn cityscapes_label_id(train_id: u8) -> Option<u8> {
    let mut rest: &[CityscapesLabel] = &CITYSCAPES_LABELS;
    while let [label, tail @ ..] = rest {
        if label.train_id == train_id && train_id != IGNORE {
            return Some(label.id);
        }
        rest = tail;
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn train_ids_round_trip_and_are_ordered() {
        assert_eq!(CITYSCAPES_TRAIN[0].name, "road");
        assert_eq!(CITYSCAPES_TRAIN[13].name, "car");
        assert_eq!(CITYSCAPES_TRAIN[18].name, "bicycle");
        for t in 0..19u8 {
            let id = cityscapes_label_id(t).unwrap();
            assert_eq!(cityscapes_train_id(id), t);
        }
        assert_eq!(cityscapes_train_id(14), IGNORE); // guard rail has no train id
        assert_eq!(cityscapes_train_id(200), IGNORE);
        assert_eq!(cityscapes_label_id(IGNORE), None);
    }

    #[test]
    fn label_table_is_indexed_by_id() {
        for (i, label) in CITYSCAPES_LABELS.iter().enumerate() {
            assert_eq!(label.id as usize, i);
        }
        assert_eq!(VKITTI2[VKITTI2_UNDEFINED as usize].name, "Undefined");
    }
}
