//! The dataset readers on the real samples in `shared/data` and on files made here: exact
//! ground truth, every layout, and the errors bad input gives.

mod bad_input;
mod fixtures;
mod layouts;
mod pfm;
mod real;
