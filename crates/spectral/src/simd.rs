//! Runtime choice of the widest vector instructions for hand-written kernels (the block
//! solve and Gram–Schmidt updates here, the elementwise SI-HKS loops in
//! heatseek-descriptor), and a guard for code that runs after faer's AVX-512 products.
//!
//! The crate is compiled for baseline x86-64 (SSE2); a kernel run through [`dispatch`] is
//! compiled again inside functions that enable AVX-512 or AVX2 and the best one the CPU has
//! is called. Kernels use plain multiplies, adds and divides (no fused multiply-add), so
//! every variant gives the same bits.

/// Runs `kernel` compiled for the best instruction set available. `kernel` should be a
/// closure marked `#[inline(always)]` calling `#[inline(always)]` code, so that it is
/// compiled inside the feature-enabled wrapper.
#[inline(always)]
pub fn dispatch<R>(kernel: impl FnOnce() -> R) -> R {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f") {
            // SAFETY: the CPU has the feature.
            return unsafe { avx512(kernel) };
        } else if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has the feature.
            return unsafe { avx2(kernel) };
        }
    }
    kernel()
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn avx512<R>(kernel: impl FnOnce() -> R) -> R {
    kernel()
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn avx2<R>(kernel: impl FnOnce() -> R) -> R {
    kernel()
}

/// `vzeroupper` when the CPU has AVX: call after a faer product. Its AVX-512 kernels can
/// return with the upper halves of the vector registers dirty, and then every SSE
/// instruction compiled for baseline x86-64 (and glibc's `exp`, `hypot`) pays a state
/// transition: measured on the cat's SI-HKS, `Kernel::new` (a few thousand `exp`) took
/// 0.97 ms without it and 0.14 ms with it.
#[inline(always)]
pub fn zero_upper() {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx") {
            // SAFETY: the CPU has the feature.
            unsafe { vzeroupper() }
        }
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
unsafe fn vzeroupper() {
    std::arch::x86_64::_mm256_zeroupper();
}
