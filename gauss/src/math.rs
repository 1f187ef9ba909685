//! The transcendental functions of the Gaussian blocks, from the `libm` crate (a pure-Rust port
//! of musl's) instead of the platform's C library: the host (glibc on Linux) and the plugins
//! (wasi-libc, musl's code of another vintage) then compute the same bits from the same inputs,
//! which is what lets the host check a plugin's policy against its own (`tests/tests/
//! host_kernels.rs`) — glibc's and musl's `exp`, `sin` and `cos` differ in the last bit for some
//! arguments. The n² kernel has its own [`crate::kernel::exp`]; `sqrt` is exact everywhere.

/// e^x.
#[inline]
pub fn exp(x: f64) -> f64 {
    libm::exp(x)
}

/// The natural logarithm.
#[inline]
pub fn ln(x: f64) -> f64 {
    libm::log(x)
}

/// The sine (radians).
#[inline]
pub fn sin(x: f64) -> f64 {
    libm::sin(x)
}

/// The cosine (radians).
#[inline]
pub fn cos(x: f64) -> f64 {
    libm::cos(x)
}
