//! What a learner steps: the [`env::Environment`] trait, the game as an environment with the
//! learner side's bonuses and action frame ([`game`]), and the decision interval ([`decision`]).

pub mod decision;
pub mod env;
pub mod game;
