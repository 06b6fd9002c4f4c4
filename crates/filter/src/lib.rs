//! A generic particle filter in the spirit of ParticleFilters.jl, and the Monte Carlo
//! localisation parts for the keeper field.
//!
//! [`core`] holds the filter ([`ParticleFilter`]) and the traits of its replaceable parts:
//! [`Predict`], [`Reweight`], [`Resample`], [`Postprocess`], [`Support`]. [`pose`] holds the
//! parts for robot poses; uniform MCL and standard MCL are two choices of the observation
//! model and the resampling threshold ([`pose_filter`]).

pub mod core;
mod fastmath;
pub mod pose;

pub use crate::core::{
    FilterStats, NoPostprocess, ParticleFilter, Postprocess, Predict, Resample, Reweight, Support, Systematic,
    effective_sample_size,
};
pub use crate::pose::{
    Detection, FreeSpace, Jitter, LandmarkGate, LandmarkGaussian, LandmarkModel, LandmarkSensor, Odometry, PoseEstimate,
    PoseFilter, PoseMotion, Target, pose_filter,
};
pub use rtqmdp_world::FilterKind;
