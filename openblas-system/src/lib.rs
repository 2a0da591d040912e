//! Links the system OpenBLAS, whose BLAS and LAPACK routines (symmetric eigendecompositions,
//! Cholesky factors, products) clarabel's PSD cone calls through the `blas` and `lapack`
//! declarations. No Rust code: the build script's link line is the whole crate.
#![no_std]
