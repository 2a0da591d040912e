//! Solving the design's LMIs (posed in eps_design::lmi): the SDP front end over clarabel,
//! Theorem 2 synthesis and the Theorem 1 analysis test.
pub mod analysis;
pub mod sdp;
pub mod synth;
