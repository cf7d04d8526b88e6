//! Public weights in (docs/public-weights.md), each against files written by the official
//! code: E^D from a torchvision ResNet, the stereo branch from RAFT-Stereo.

mod cli;
#[path = "import/raft_stereo.rs"]
mod raft_stereo;
#[path = "import/resnet.rs"]
mod resnet;
#[path = "import/run.rs"]
mod run;
