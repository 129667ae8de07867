//! Run-time choice of the widest vector instructions the CPU has, for the stage loops.
//!
//! The twins' loops are written so that the compiler vectorises them (fixed-size blocks,
//! branch-free masks). Built for the x86-64 baseline they get 4-wide SSE2; [`multiversion!`]
//! compiles a function's body a second time with AVX2 enabled (8-wide) and picks that copy at
//! run time when the CPU has AVX2. FMA is not enabled, and vectorising never reorders a float
//! sum, so both copies give the same results bit for bit (the GPU equality tests hold either
//! way).

/// Defines `fn NAME(ARGS) -> RET` whose body is compiled twice on x86-64, for the baseline and
/// for AVX2, and runs the AVX2 copy when the CPU has it (checked once and cached by `std`).
/// Callees that the body inlines (`#[inline]` helpers, closures, iterator adapters) are compiled
/// with it. On other architectures it is the plain function.
macro_rules! multiversion {
    (
        $(#[$meta:meta])*
        $vis:vis fn $name:ident($($arg:ident: $ty:ty),* $(,)?) $(-> $ret:ty)? $body:block
    ) => {
        $(#[$meta])*
        $vis fn $name($($arg: $ty),*) $(-> $ret)? {
            #[inline(always)]
            fn body($($arg: $ty),*) $(-> $ret)? $body
            #[cfg(target_arch = "x86_64")]
            {
                #[target_feature(enable = "avx2")]
                unsafe fn avx2($($arg: $ty),*) $(-> $ret)? {
                    body($($arg),*)
                }
                if std::is_x86_feature_detected!("avx2") {
                    // SAFETY: `avx2` only needs the AVX2 instructions, which this CPU has
                    // (checked just above).
                    return unsafe { avx2($($arg),*) };
                }
            }
            body($($arg),*)
        }
    };
}

pub(crate) use multiversion;
