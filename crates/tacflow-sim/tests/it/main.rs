//! The integration tests of the placing simulator, one test binary (one link) with a module per
//! subject: the sensor models and the closed-loop trials.

mod camera;
mod models;
mod sim;
