//! Whole-model tests of the int8 path on hand-built int8 files.
