//! How each kind of object is assembled from primitives, with random sizes and colours.
//! Positions are ground coordinates (x, z of the footprint; heights above the road).

mod structures;
mod vegetation;
mod vehicles;

pub use structures::{
    building, guard_rail, misc, sign_post, street_lamp, traffic_light, utility_pole,
};
pub use vegetation::{bush, crown, hedge, hill, tree};
pub use vehicles::vehicle;
