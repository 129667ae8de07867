//! Bounds on what a frame may claim, shared by the image-file loader and the JPEG decoder (a
//! bottom module: both use it, it uses neither).

/// Largest width or height of a frame file the loaders decode, px. Four times a 4K camera's
/// width: no tactile camera comes near it, and it bounds what a forged header can ask for.
pub const MAX_FRAME_SIDE: u32 = 16_384;

/// Most memory a decoder may hold for one frame, bytes. An 8K RGBA frame (133 MB) fits; a
/// 13000 x 13000 decompression bomb (507 MB as RGB) does not.
pub const MAX_DECODE_BYTES: u64 = 256 << 20;
