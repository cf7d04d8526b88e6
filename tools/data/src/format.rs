//! The dataset layouts by name, as the command lines spell them.

use s3m_core::classes::{CITYSCAPES_TRAIN, Class, VKITTI2};
use std::fmt;
use std::str::FromStr;

/// A dataset layout that [`open`](super::open) reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Format {
    Vkitti2,
    Kitti2015,
    Kitti2012,
    #[serde(rename = "flyingthings3d")]
    FlyingThings3d,
    Middlebury,
    /// A text file listing `left right [disparity] [labels]` per line.
    List,
}

impl Format {
    pub const ALL: [Format; 6] = [
        Format::Vkitti2,
        Format::Kitti2015,
        Format::Kitti2012,
        Format::FlyingThings3d,
        Format::Middlebury,
        Format::List,
    ];

    /// The name accepted by [`FromStr`] and printed by [`Display`](fmt::Display).
    pub fn name(&self) -> &'static str {
        match self {
            Format::Vkitti2 => "vkitti2",
            Format::Kitti2015 => "kitti2015",
            Format::Kitti2012 => "kitti2012",
            Format::FlyingThings3d => "flyingthings3d",
            Format::Middlebury => "middlebury",
            Format::List => "list",
        }
    }

    /// The label space of the dataset's semantic ground truth (ids index this table);
    /// `None` where the dataset has none or, for list files, it is not known.
    pub fn classes(&self) -> Option<&'static [Class]> {
        match self {
            Format::Vkitti2 => Some(&VKITTI2),
            Format::Kitti2015 => Some(&CITYSCAPES_TRAIN),
            _ => None,
        }
    }
}

impl fmt::Display for Format {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A format name that is not one of [`Format::ALL`].
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown dataset format {:?}: expected one of {names}", .0, names = Format::ALL.map(|f| f.name()).join(", "))]
pub struct UnknownFormat(pub String);

impl FromStr for Format {
    type Err = UnknownFormat;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Format::ALL
            .into_iter()
            .find(|f| f.name().eq_ignore_ascii_case(s))
            .ok_or_else(|| UnknownFormat(s.to_string()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_imply_label_spaces() {
        for f in Format::ALL {
            assert_eq!(f.name().parse::<Format>(), Ok(f));
        }
        assert_eq!("KITTI2015".parse::<Format>(), Ok(Format::Kitti2015));
        assert!(
            "kitti"
                .parse::<Format>()
                .unwrap_err()
                .to_string()
                .contains("\"kitti\"")
        );
        assert_eq!(Format::Vkitti2.classes().map(<[Class]>::len), Some(15));
        assert_eq!(Format::Kitti2015.classes().map(<[Class]>::len), Some(19));
        assert_eq!(Format::Kitti2015.classes().unwrap()[0].name, "road");
        for f in [
            Format::Kitti2012,
            Format::FlyingThings3d,
            Format::Middlebury,
            Format::List,
        ] {
            assert_eq!(f.classes(), None);
        }
    }
}
