//! The learning algorithms, one file or folder each, reading beside the paper's section: each
//! defines its settings and implements [`crate::registry::LearnerConfig`] for them, and
//! [`crate::registry`] names it once.

pub mod a3c;
pub mod ddpg;
pub mod ppo;
pub mod sac;
pub mod td3;
