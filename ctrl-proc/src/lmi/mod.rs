//! Linear matrix inequalities: the SDP front end, the design problem, Theorem 2 synthesis and
//! the Theorem 1 analysis test.
pub mod analysis;
pub mod design;
pub mod sdp;
pub mod synth;
