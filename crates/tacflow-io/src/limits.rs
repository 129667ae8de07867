//! Bounds on what a frame may claim, shared by the image-file loader and the JPEG decoder (a
//! bottom module: both use it, it uses neither).

/// Largest width or height of a frame file the loaders decode, px. Four times a 4K camera's
/// width: no tactile camera comes near it, and it bounds what a forged header can ask for.
pub const MAX_FRAME_SIDE: u32 = 16_384;

/// Most memory a decoder may hold for one frame, bytes. An 8K RGBA frame (133 MB) fits; a
/// 13000 x 13000 decompression bomb (507 MB as RGB) does not.
pub const MAX_DECODE_BYTES: u64 = 256 << 20;

/// Refuses a raw RGB8 frame size (`--stdin-rgb`, `stdin_rgb=`) beyond these limits before any
/// buffer is allocated: a side of 0 or over [`MAX_FRAME_SIDE`], or more than
/// [`MAX_DECODE_BYTES`] a frame.
pub(crate) fn check_raw_rgb_size(width: u32, height: u32) -> crate::error::Result<()> {
    // u128: 2^32 - 1 a side overflows u64 times 3.
    let bytes = u128::from(width) * u128::from(height) * 3;
    if width == 0
        || height == 0
        || width > MAX_FRAME_SIDE
        || height > MAX_FRAME_SIDE
        || bytes > u128::from(MAX_DECODE_BYTES)
    {
        return Err(crate::error::IoError::Spec(format!(
            "raw RGB frames of {width}x{height} px are outside the frame limits (1 to \
             {MAX_FRAME_SIDE} px a side, {} MiB a frame)",
            MAX_DECODE_BYTES >> 20
        )));
    }
    Ok(())
}

/// Refuses a `w` x `h` px frame before the decoder allocates it (a decompression bomb), with
/// the core file loader's limits.
pub(crate) fn check_decode_limit(w: u32, h: u32) -> crate::error::Result<()> {
    if w > MAX_FRAME_SIDE
        || h > MAX_FRAME_SIDE
        || u64::from(w) * u64::from(h) * 3 > MAX_DECODE_BYTES
    {
        return Err(crate::error::IoError::Jpeg(format!(
            "a {w}x{h} px frame is larger than the decode limits ({} px a side, {} MiB)",
            MAX_FRAME_SIDE,
            MAX_DECODE_BYTES >> 20
        )));
    }
    Ok(())
}
