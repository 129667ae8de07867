//! Run-time choice of the widest vector instructions the CPU has, for the stage loops.
//!
//! The twins' loops are written so that the compiler vectorises them (fixed-size blocks,
//! branch-free masks). Built for the x86-64 baseline they get 4-wide SSE2; [`multiversion!`]
//! compiles a function's body a second time with AVX2 enabled (8-wide) and picks that copy at
//! run time when the CPU has AVX2. The candidate search and dot measuring get a third copy with
//! AVX-512 (32 vector registers, mask registers, 16-wide integer lanes where the compiler
//! chooses them): on the AMD EPYC (Zen 5) of docs/benchmarks.md it cut their time by about a
//! seventh. Rust never fuses a multiply and an add (AVX-512F implies FMA, which stays unused),
//! and vectorising never reorders a float sum, so every copy gives the same results bit for bit
//! (the GPU equality tests hold either way).
//!
//! Three loops have shapes the compiler does not vectorise well, so they are written with AVX2
//! intrinsics behind the same run-time check ([`pixel_sums`]: R+G+B of RGB8 pixels;
//! [`window_sums`]: a row's running box sums; [`beats_3x3`]: the candidate search's threshold
//! and 3x3 test of a 64-pixel chunk, whose shifted loads the compiler rebuilt from shuffles).
//! The first two are integer sums, exact in any order; the third makes the portable test's
//! comparisons, NaN included. A fourth, the smoothing's tap sums ([`weighted_sums`]), is
//! written with AVX-512 intrinsics behind a check of its own: 16 lanes a vector, each a product
//! then an add in the portable loop's order. So they equal the portable loops (which CPUs
//! without these instructions run, and which the tests compare them with) and the shader.
//!
//! [`with_simd_level`] limits one thread to a lower [`SimdLevel`], so that one machine runs
//! and compares every copy (`tests/it/simd_levels.rs`), or times them side by side.

/// Defines `fn NAME(ARGS) -> RET` whose body is compiled twice on x86-64, for the baseline and
/// for AVX2, and runs the AVX2 copy when the CPU has it (checked once and cached by `std`).
/// Written `multiversion! { avx512; fn ... }`, the body gets a third copy, compiled for AVX-512F
/// and AVX-512VL, which runs first where the CPU has them ([`has_avx512`]). Callees that the body
/// inlines (`#[inline]` helpers, closures, iterator adapters) are compiled with it. On other
/// architectures it is the plain function.
macro_rules! multiversion {
    (avx512; $($item:tt)*) => {
        multiversion!(@tiers true; $($item)*);
    };
    (
        @tiers $avx512:literal;
        $(#[$meta:meta])*
        $vis:vis fn $name:ident($($arg:ident: $ty:ty),* $(,)?) $(-> $ret:ty)? $body:block
    ) => {
        $(#[$meta])*
        $vis fn $name($($arg: $ty),*) $(-> $ret)? {
            #[inline(always)]
            fn body($($arg: $ty),*) $(-> $ret)? $body
            #[cfg(target_arch = "x86_64")]
            {
                // Without the marker `$avx512` is false and this copy is never called (the
                // compiler drops it).
                #[target_feature(enable = "avx512f,avx512vl")]
                unsafe fn avx512($($arg: $ty),*) $(-> $ret)? {
                    body($($arg),*)
                }
                if $avx512 && $crate::cpu::simd::has_avx512() {
                    // SAFETY: `avx512` only needs the AVX-512F and AVX-512VL instructions, which
                    // this CPU has (checked just above).
                    return unsafe { avx512($($arg),*) };
                }
                #[target_feature(enable = "avx2")]
                unsafe fn avx2($($arg: $ty),*) $(-> $ret)? {
                    body($($arg),*)
                }
                if $crate::cpu::simd::has_avx2() {
                    // SAFETY: `avx2` only needs the AVX2 instructions, which this CPU has
                    // (checked just above).
                    return unsafe { avx2($($arg),*) };
                }
            }
            body($($arg),*)
        }
    };
    ($($item:tt)*) => {
        multiversion!(@tiers false; $($item)*);
    };
}

pub(crate) use multiversion;

/// `out[i]` = R + G + B of pixel `i` of the RGB8 row-major `rgb`, for the leading pixels that
/// whole 8-pixel AVX2 blocks cover. Returns how many pixels it wrote: 0 where the CPU has no
/// AVX2; the caller sums the rest. (The compiler's own vector code for this takes 4 pixels
/// through a dozen shuffles; the byte shuffle and two multiply-adds below take 8.)
#[inline(always)]
pub(crate) fn pixel_sums(rgb: &[u8], out: &mut [u32]) -> usize {
    #[cfg(target_arch = "x86_64")]
    if has_avx2() {
        // SAFETY: `avx2_pixel_sums` only needs the AVX2 instructions, which this CPU has
        // (checked just above).
        return unsafe { x86::avx2_pixel_sums(rgb, out) };
    }
    let _ = (rgb, out);
    0
}

/// The widest vector instructions that the CPU stages may use on a thread, whatever the CPU
/// has. Every level gives the same results bit for bit; a lower one is for tests and benchmarks
/// that compare them on one machine ([`with_simd_level`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum SimdLevel {
    /// The x86-64 baseline (SSE2) or the target's own: the portable loops.
    Portable,
    /// AVX2 where the CPU has it.
    Avx2,
    /// AVX-512F and AVX-512VL where the CPU has them (the default: the widest there is).
    Avx512,
}

thread_local! {
    /// This thread's [`SimdLevel`] limit.
    static LEVEL_LIMIT: std::cell::Cell<SimdLevel> = const { std::cell::Cell::new(SimdLevel::Avx512) };
}

/// Runs `f` with the CPU stages on this thread limited to `level` (and to what the CPU has),
/// then restores the thread's previous limit, also when `f` panics. An inner call sets its own
/// limit for its `f`, above or below the outer one; other threads keep theirs. The stages of a
/// [`crate::MarkerTracker`] on the CPU backend run on the calling thread, so
/// `with_simd_level(SimdLevel::Avx2, || tracker.process(&frame))` measures or tests the AVX2
/// copies on an AVX-512 machine. The results equal those of every other level bit for bit.
pub fn with_simd_level<R>(level: SimdLevel, f: impl FnOnce() -> R) -> R {
    struct Restore(SimdLevel);
    impl Drop for Restore {
        fn drop(&mut self) {
            LEVEL_LIMIT.with(|l| l.set(self.0));
        }
    }
    let _restore = Restore(LEVEL_LIMIT.with(|l| l.replace(level)));
    f()
}

/// The level the CPU stages run at on this thread now: the widest that both the CPU and this
/// thread's limit ([`with_simd_level`]) allow.
pub fn simd_level() -> SimdLevel {
    if has_avx512() {
        SimdLevel::Avx512
    } else if has_avx2() {
        SimdLevel::Avx2
    } else {
        SimdLevel::Portable
    }
}

/// Whether this thread's limit allows `level`.
#[inline(always)]
fn allowed(level: SimdLevel) -> bool {
    LEVEL_LIMIT.with(|l| l.get()) >= level
}

/// Whether the CPU runs the AVX2 helpers below and the AVX2 copies of [`multiversion!`] (x86-64
/// with AVX2, checked once and cached, and this thread's [`SimdLevel`] allows it).
#[inline(always)]
pub(crate) fn has_avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    return std::is_x86_feature_detected!("avx2") && allowed(SimdLevel::Avx2);
    #[cfg(not(target_arch = "x86_64"))]
    false
}

/// Sliding-window sums of one padded row: `out[0] = first`, then
/// `out[x] = out[x - 1] + pad[x + win] - pad[x]`, in wrapping u32 arithmetic (exact whenever
/// the true sums fit a u32). Returns false, writing nothing, where [`has_avx2`] is false.
/// A scalar running sum is one serial chain of adds; here 8 steps at a time are prefix-summed
/// inside a vector register and only the carry passes from one vector to the next.
#[inline(always)]
pub(crate) fn window_sums(pad: &[u32], win: usize, first: u32, out: &mut [u32]) -> bool {
    #[cfg(target_arch = "x86_64")]
    if has_avx2() {
        // SAFETY: `avx2_window_sums` only needs the AVX2 instructions, which this CPU has
        // (checked just above).
        unsafe { x86::avx2_window_sums(pad, win, first, out) };
        return true;
    }
    let _ = (pad, win, first, out);
    false
}

/// Pixels of the candidate search's chunk that [`beats_3x3`] tests.
pub(crate) const CHUNK_3X3: usize = 64;

/// The candidate search's threshold and 3x3 test for the 64 pixels `row[1..65]`, whose
/// neighbours are `above[0..66]`, `row[0..66]` and `below[0..66]`: bit k of the result is set
/// when pixel k + 1 is not below `threshold`, no pixel of `above` and the left one beats it
/// with `>=` and no pixel of `below` and the right one with `>`. The same tests as the
/// portable `beats_neighbours` (negated comparisons, so NaN answers alike). `None` where
/// [`has_avx2`] is false. (The compiler's vector code for the fixed chunk rebuilds the
/// neighbours' shifted loads from shuffles of the last vectors.)
#[inline(always)]
pub(crate) fn beats_3x3(rows: [&[f32; CHUNK_3X3 + 2]; 3], threshold: f32) -> Option<u64> {
    #[cfg(target_arch = "x86_64")]
    if has_avx2() {
        // SAFETY: `avx2_beats_3x3` only needs the AVX2 instructions, which this CPU has
        // (checked just above).
        return Some(unsafe { x86::avx2_beats_3x3(rows, threshold) });
    }
    let _ = (rows, threshold);
    None
}

/// Whether the CPU runs the AVX-512 helpers below and the `avx512` copies of [`multiversion!`]
/// (x86-64 with AVX-512F and AVX-512VL, checked once and cached, and this thread's
/// [`SimdLevel`] allows it).
#[inline(always)]
pub(crate) fn has_avx512() -> bool {
    #[cfg(target_arch = "x86_64")]
    return std::is_x86_feature_detected!("avx512f")
        && std::is_x86_feature_detected!("avx512vl")
        && allowed(SimdLevel::Avx512);
    #[cfg(not(target_arch = "x86_64"))]
    false
}

/// Outputs per block of [`weighted_sums`]: two 512-bit vectors.
pub(crate) const WEIGHTED_BLOCK: usize = 32;

/// The smoothing's tap sums: `out[j] = sum over k of weights[k] * rows[k][j]`, each a product
/// then an add (no fused multiply-add), summed from 0 in increasing k, for the leading
/// [`WEIGHTED_BLOCK`]-output blocks of `out` (every row at least `out.len()` long). Returns how
/// many outputs it wrote: 0 where [`has_avx512`] is false. The same operations in the same
/// order as the portable loop, so the same results bit for bit, 16 lanes a vector. (Built with
/// AVX-512 enabled, the compiler's own code for the portable loop keeps to 256-bit vectors.)
#[inline(always)]
pub(crate) fn weighted_sums<const TAPS: usize>(
    weights: &[f32; TAPS],
    rows: &[&[f32]; TAPS],
    out: &mut [f32],
) -> usize {
    #[cfg(target_arch = "x86_64")]
    if has_avx512() {
        // SAFETY: `avx512_weighted_sums` only needs the AVX-512F instructions, which this CPU
        // has (checked just above).
        return unsafe { x86::avx512_weighted_sums(weights, rows, out) };
    }
    let _ = (weights, rows, out);
    0
}

#[cfg(target_arch = "x86_64")]
mod x86 {
    use std::arch::x86_64::{
        __m128i, __m256i, _mm256_add_epi32, _mm256_and_ps, _mm256_cmp_ps, _mm256_loadu_ps,
        _mm256_loadu_si256, _mm256_madd_epi16, _mm256_maddubs_epi16, _mm256_movemask_ps,
        _mm256_permute2x128_si256, _mm256_permutevar8x32_epi32, _mm256_set1_epi16,
        _mm256_set1_epi32, _mm256_set1_epi8, _mm256_set1_ps, _mm256_set_m128i, _mm256_setr_epi8,
        _mm256_shuffle_epi32, _mm256_shuffle_epi8, _mm256_slli_si256, _mm256_storeu_si256,
        _mm256_sub_epi32, _mm512_add_ps, _mm512_loadu_ps, _mm512_mul_ps, _mm512_set1_ps,
        _mm512_setzero_ps, _mm512_storeu_ps, _mm_loadu_si128, _CMP_NGE_UQ, _CMP_NGT_UQ,
        _CMP_NLT_UQ,
    };

    /// u32 lanes of a 256-bit vector.
    const LANES: usize = 8;

    /// f32 lanes of a 512-bit vector.
    const LANES_512: usize = 16;

    /// See [`super::weighted_sums`].
    #[target_feature(enable = "avx512f")]
    pub(super) fn avx512_weighted_sums<const TAPS: usize>(
        weights: &[f32; TAPS],
        rows: &[&[f32]; TAPS],
        out: &mut [f32],
    ) -> usize {
        const BLOCK: usize = super::WEIGHTED_BLOCK;
        let full = out.len() / BLOCK * BLOCK;
        // Every row cut to the blocks once: no bounds check inside the loop. (A plain loop:
        // `array::from_fn`'s closure stayed out of line.)
        let mut cut: [&[f32]; TAPS] = [&[]; TAPS];
        for (c, row) in cut.iter_mut().zip(rows) {
            *c = &row[..full];
        }
        let rows = cut;
        for (b, o) in out[..full].chunks_exact_mut(BLOCK).enumerate() {
            let x = b * BLOCK;
            let (mut low, mut high) = (_mm512_setzero_ps(), _mm512_setzero_ps());
            for (&wk, row) in weights.iter().zip(&rows) {
                let wk = _mm512_set1_ps(wk);
                // SAFETY: x + BLOCK <= full, the length of every cut row, so both loads read
                // 16 f32 inside `row`; unaligned loads need no alignment.
                let (a, c) = unsafe {
                    let at = row.as_ptr().add(x);
                    (_mm512_loadu_ps(at), _mm512_loadu_ps(at.add(LANES_512)))
                };
                low = _mm512_add_ps(low, _mm512_mul_ps(wk, a));
                high = _mm512_add_ps(high, _mm512_mul_ps(wk, c));
            }
            // SAFETY: `o` is BLOCK = 32 f32; unaligned stores need no alignment.
            unsafe {
                _mm512_storeu_ps(o.as_mut_ptr(), low);
                _mm512_storeu_ps(o.as_mut_ptr().add(LANES_512), high);
            }
        }
        full
    }

    /// See [`super::window_sums`].
    #[target_feature(enable = "avx2")]
    pub(super) fn avx2_window_sums(pad: &[u32], win: usize, first: u32, out: &mut [u32]) {
        let Some((o0, rest)) = out.split_first_mut() else {
            return;
        };
        *o0 = first;
        let (adds, subs) = (&pad[win + 1..][..rest.len()], &pad[1..][..rest.len()]);
        let last_lane = _mm256_set1_epi32(LANES as i32 - 1);
        let mut carry = _mm256_set1_epi32(first as i32);
        let done = rest.len() / LANES * LANES;
        for ((o, add), sub) in rest[..done]
            .chunks_exact_mut(LANES)
            .zip(adds.chunks_exact(LANES))
            .zip(subs.chunks_exact(LANES))
        {
            // SAFETY: `add` and `sub` are 8 u32s (32 bytes); unaligned loads need no alignment.
            let (a, b) = unsafe {
                (
                    _mm256_loadu_si256(add.as_ptr().cast::<__m256i>()),
                    _mm256_loadu_si256(sub.as_ptr().cast::<__m256i>()),
                )
            };
            // Prefix sum of the 8 steps: within each 128-bit half by two shifted adds, then the
            // low half's total (its lane 3) added to the high half.
            let mut v = _mm256_sub_epi32(a, b);
            v = _mm256_add_epi32(v, _mm256_slli_si256::<4>(v));
            v = _mm256_add_epi32(v, _mm256_slli_si256::<8>(v));
            let low_total = _mm256_permute2x128_si256::<0x08>(_mm256_shuffle_epi32::<0xFF>(v), v);
            v = _mm256_add_epi32(v, low_total);
            // SAFETY: `o` is 8 u32s (32 bytes); the unaligned store needs no alignment.
            unsafe {
                _mm256_storeu_si256(o.as_mut_ptr().cast::<__m256i>(), _mm256_add_epi32(v, carry))
            };
            // The carry advances by the block's own total, broadcast from the prefix sum
            // before the carry enters it: one add a block on the loop-carried chain, not an
            // add and a cross-lane permute.
            carry = _mm256_add_epi32(carry, _mm256_permutevar8x32_epi32(v, last_lane));
        }
        let mut sum = rest[..done].last().copied().unwrap_or(first);
        for ((o, &add), &sub) in rest[done..]
            .iter_mut()
            .zip(&adds[done..])
            .zip(&subs[done..])
        {
            sum = sum.wrapping_add(add).wrapping_sub(sub);
            *o = sum;
        }
    }

    /// See [`super::beats_3x3`].
    #[target_feature(enable = "avx2")]
    pub(super) fn avx2_beats_3x3(
        [above, row, below]: [&[f32; super::CHUNK_3X3 + 2]; 3],
        threshold: f32,
    ) -> u64 {
        let thr = _mm256_set1_ps(threshold);
        let mut bits = 0u64;
        for b in (0..super::CHUNK_3X3).step_by(LANES) {
            // SAFETY: every load reads 8 f32 at offsets b..b + 10 of a 66-f32 array (b <= 56);
            // unaligned loads need no alignment.
            let at = |r: &[f32; super::CHUNK_3X3 + 2], k: usize| unsafe {
                _mm256_loadu_ps(r.as_ptr().add(b + k))
            };
            let v = at(row, 1);
            // !(q >= v): not greater or equal, NaN true; !(q > v) likewise.
            let earlier = _mm256_and_ps(
                _mm256_and_ps(
                    _mm256_cmp_ps::<_CMP_NGE_UQ>(at(above, 0), v),
                    _mm256_cmp_ps::<_CMP_NGE_UQ>(at(above, 1), v),
                ),
                _mm256_and_ps(
                    _mm256_cmp_ps::<_CMP_NGE_UQ>(at(above, 2), v),
                    _mm256_cmp_ps::<_CMP_NGE_UQ>(at(row, 0), v),
                ),
            );
            let later = _mm256_and_ps(
                _mm256_and_ps(
                    _mm256_cmp_ps::<_CMP_NGT_UQ>(at(row, 2), v),
                    _mm256_cmp_ps::<_CMP_NGT_UQ>(at(below, 0), v),
                ),
                _mm256_and_ps(
                    _mm256_cmp_ps::<_CMP_NGT_UQ>(at(below, 1), v),
                    _mm256_cmp_ps::<_CMP_NGT_UQ>(at(below, 2), v),
                ),
            );
            let reached = _mm256_cmp_ps::<_CMP_NLT_UQ>(v, thr);
            let pass = _mm256_and_ps(_mm256_and_ps(earlier, later), reached);
            // One bit a lane (its sign bit: all ones where the tests pass).
            bits |= u64::from(_mm256_movemask_ps(pass) as u8) << b;
        }
        bits
    }

    /// Pixels per block: 4 in each 128-bit lane.
    const BLOCK_PX: usize = 8;
    /// Bytes of RGB8 per pixel.
    const PX_BYTES: usize = 3;

    /// See [`super::pixel_sums`].
    #[target_feature(enable = "avx2")]
    pub(super) fn avx2_pixel_sums(rgb: &[u8], out: &mut [u32]) -> usize {
        // A block's 24 bytes are loaded as bytes 0..16 (pixels 0..4 in bytes 0..12) and bytes
        // 8..24 (pixels 4..8 in bytes 4..16). The shuffle spreads each lane's 4 pixels to
        // [R G B 0] per 32-bit lane (index -1 writes a zero byte) ...
        #[rustfmt::skip]
        let spread = _mm256_setr_epi8(
            0, 1, 2, -1, 3, 4, 5, -1, 6, 7, 8, -1, 9, 10, 11, -1,
            4, 5, 6, -1, 7, 8, 9, -1, 10, 11, 12, -1, 13, 14, 15, -1,
        );
        // ... then R+G and B+0 as 16-bit sums (bytes times 1, unsigned), then their 32-bit sum.
        let (ones_u8, ones_i16) = (_mm256_set1_epi8(1), _mm256_set1_epi16(1));
        let mut blocks = 0;
        for (o, px) in out
            .chunks_exact_mut(BLOCK_PX)
            .zip(rgb.chunks_exact(BLOCK_PX * PX_BYTES))
        {
            let (low, high) = (&px[..16], &px[8..24]);
            // SAFETY: `low` and `high` are 16 bytes each; the unaligned load needs no alignment.
            let v = unsafe {
                _mm256_set_m128i(
                    _mm_loadu_si128(high.as_ptr().cast::<__m128i>()),
                    _mm_loadu_si128(low.as_ptr().cast::<__m128i>()),
                )
            };
            let pairs = _mm256_maddubs_epi16(_mm256_shuffle_epi8(v, spread), ones_u8);
            let sums = _mm256_madd_epi16(pairs, ones_i16);
            // SAFETY: `o` is 8 u32s, 32 bytes; the unaligned store needs no alignment.
            unsafe { _mm256_storeu_si256(o.as_mut_ptr().cast::<__m256i>(), sums) };
            blocks += 1;
        }
        blocks * BLOCK_PX
    }
}
