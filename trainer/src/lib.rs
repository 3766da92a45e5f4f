//! `obqac-train`: the paper's RL baseline trained here, reproducibly from a seed. The agent (a 1-D
//! DDPG, [`ddpg`]) learns on one body axis ([`env`]) in the training loop ([`learn`]); the
//! controller in `obqac-core` uses it twice (x and y). [`run`] is `obqac train rl`'s command.

pub mod ddpg;
pub mod distil;
pub mod env;
pub mod learn;
pub mod run;
