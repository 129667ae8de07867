//! `sensor_msgs/CompressedImage` and `sensor_msgs/Image`: camera frames on a topic or in a
//! recording.

use serde::{Deserialize, Serialize};

use crate::schema::message;
use crate::std_msgs::Header;

/// `sensor_msgs/msg/CompressedImage`: one encoded frame (tacflow writes the camera's JPEG
/// bytes unchanged, `format` "jpeg").
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct CompressedImage {
    /// stamp: capture time; frame_id: the camera.
    pub header: Header,
    /// The encoding: "jpeg" or "png", optionally after a pixel format ("rgb8; jpeg
    /// compressed bgr8", as image_transport writes it).
    pub format: String,
    /// The encoded bytes.
    #[serde(with = "serde_bytes")]
    pub data: Vec<u8>,
}
message!(
    CompressedImage,
    "sensor_msgs/msg/CompressedImage",
    "msg/sensor_msgs/CompressedImage.msg",
    [Header]
);

/// `sensor_msgs/msg/Image`: one frame of raw pixels.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Image {
    /// stamp: capture time; frame_id: the camera.
    pub header: Header,
    /// Rows, px.
    pub height: u32,
    /// Columns, px.
    pub width: u32,
    /// Pixel format ("rgb8", "bgr8", ...).
    pub encoding: String,
    /// 1 when multi-byte pixel values are big-endian.
    pub is_bigendian: u8,
    /// Bytes per row.
    pub step: u32,
    /// `step * height` bytes.
    #[serde(with = "serde_bytes")]
    pub data: Vec<u8>,
}
message!(
    Image,
    "sensor_msgs/msg/Image",
    "msg/sensor_msgs/Image.msg",
    [Header]
);

/// The codec of a `CompressedImage`'s `format`: "jpeg" or "png" (any case), alone or as the
/// last word ("bgr8; jpeg compressed bgr8" is JPEG); `None` for anything else.
pub fn compressed_codec(format: &str) -> Option<&'static str> {
    let f = format.to_ascii_lowercase();
    let word = f.split(';').next_back().unwrap_or("").trim();
    let codec = word.split_whitespace().next().unwrap_or(word);
    match (word, codec) {
        ("jpeg" | "jpg", _) | (_, "jpeg" | "jpg") => Some("jpeg"),
        ("png", _) | (_, "png") => Some("png"),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::compressed_codec;

    #[test]
    fn codecs_of_image_transport_formats() {
        assert_eq!(compressed_codec("jpeg"), Some("jpeg"));
        assert_eq!(compressed_codec("JPEG"), Some("jpeg"));
        assert_eq!(compressed_codec("png"), Some("png"));
        assert_eq!(compressed_codec("bgr8; jpeg compressed bgr8"), Some("jpeg"));
        assert_eq!(compressed_codec("rgb8; png compressed rgb8"), Some("png"));
        assert_eq!(compressed_codec("h264"), None);
        assert_eq!(compressed_codec(""), None);
    }
}
