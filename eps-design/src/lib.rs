//! The EPS controller's design without a solver: the Takagi-Sugeno fuzzy model, the LMIs of
//! Theorem 2 as posed, their check by recomputed eigenvalues, and the certificate format
//! that records a design and is re-checked from its matrices whenever it is loaded. The
//! monitor frames a campaign's certified cells with it and links no solver; synthesis
//! (clarabel) is ctrl-proc's.

pub mod cert;
pub mod fuzzy;
pub mod lmi;
pub mod margin;
