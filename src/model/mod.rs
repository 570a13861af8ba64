//! The model of one motion primitive (SPEC.md §1): its equations, the one integrator, the
//! library format and regeneration.
//!
//! [`primitive`] holds the equations (gate, goal function, kernels, basis shapes and the one
//! gate/forcing evaluator that learning, regeneration and joining call), [`dynamics`] the one
//! integrator of the transformation system, [`library`] the learned [`library::PrimitiveType`]
//! with its TOML file and the [`library::Library`] of a directory, and [`regen`] regenerates a
//! primitive for a new start, goal and duration; [`rng`] is the one seeded random generator.

pub mod dynamics;
pub mod library;
pub mod primitive;
pub mod regen;
pub mod rng;
