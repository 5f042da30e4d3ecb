//! The machinery around learning, the same for every algorithm: the one training loop
//! ([`trainer`]) and its entry point ([`session`]), the replay learners' family
//! ([`offpolicy`]), the run folder's files ([`run_folder`], [`checkpoint`], [`tensorboard`]),
//! the evaluation of a frozen policy ([`eval`]) and the benches ([`mod@bench`]).

pub mod bench;
pub mod checkpoint;
pub mod eval;
pub mod offpolicy;
pub mod run_folder;
pub mod session;
pub mod tensorboard;
pub mod trainer;
