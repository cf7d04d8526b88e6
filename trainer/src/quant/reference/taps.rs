//! Layer outputs ("taps", docs/int8-scheme.md) in forward order.

use super::ops::Map;

/// The integer type a tap is stored as.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum TapKind {
    I8,
    I16,
    I32,
}

impl TapKind {
    /// The value range of the type.
    pub fn range(self) -> (i64, i64) {
        match self {
            TapKind::I8 => (i8::MIN.into(), i8::MAX.into()),
            TapKind::I16 => (i16::MIN.into(), i16::MAX.into()),
            TapKind::I32 => (i32::MIN.into(), i32::MAX.into()),
        }
    }
}

/// One layer output, [c, h, w] row-major.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Tap {
    pub name: String,
    pub shape: [usize; 3],
    pub kind: TapKind,
    pub data: Vec<i64>,
}

/// The taps of one run, in order.
#[derive(Debug, Default)]
pub struct Taps {
    pub list: Vec<Tap>,
}

impl Taps {
    /// Appends `map` as tap `name`. Panics if a value leaves `kind` (a reference bug).
    pub fn push(&mut self, name: &str, map: &Map, kind: TapKind) {
        let (lo, hi) = kind.range();
        if let Some(v) = map.v.iter().find(|v| !(lo..=hi).contains(*v)) {
            panic!("tap {name}: {v} does not fit {kind:?}");
        }
        self.list.push(Tap {
            name: name.to_string(),
            shape: map.shape(),
            kind,
            data: map.v.clone(),
        });
    }
}
