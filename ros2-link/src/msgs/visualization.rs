//! `visualization_msgs/Marker` and `MarkerArray`, with the fields of Jazzy
//! (textures and embedded meshes, left empty here), for RViz's marker
//! display.

use serde::{Deserialize, Serialize};

use super::geometry::{Point, Pose, Vector3};
use super::ros_type;
use super::sensor::CompressedImage;
use super::std_msgs::{ColorRgba, Duration, Header};

/// A shape of [`Marker::marker_type`]: an arrow from `points[0]` to `points[1]`.
pub const ARROW: i32 = 0;
/// A shape of [`Marker::marker_type`]: a cylinder of diameter `scale.x`
/// (and `scale.y`) and height `scale.z`, centred on the pose.
pub const CYLINDER: i32 = 3;
/// A shape of [`Marker::marker_type`]: `text`, facing the viewer.
pub const TEXT_VIEW_FACING: i32 = 9;
/// [`Marker::action`]: add or replace the marker of this `ns` and `id`.
pub const ADD: i32 = 0;
/// [`Marker::action`]: remove every marker of this `ns` (every marker, when
/// `ns` is empty).
pub const DELETE_ALL: i32 = 3;

/// `visualization_msgs/UVCoordinate`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct UvCoordinate {
    /// u, 0 to 1.
    pub u: f32,
    /// v, 0 to 1.
    pub v: f32,
}

/// `visualization_msgs/MeshFile`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct MeshFile {
    /// The file's name.
    pub filename: String,
    /// Its bytes.
    pub data: Vec<u8>,
}

/// `visualization_msgs/Marker`: one shape in `header.frame_id`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Marker {
    /// When, and the frame of the pose.
    pub header: Header,
    /// The namespace; with `id`, the marker's identity.
    pub ns: String,
    /// The id within `ns`.
    pub id: i32,
    /// The shape ([`ARROW`], [`CYLINDER`], ...).
    #[serde(rename = "type")]
    pub marker_type: i32,
    /// [`ADD`] or [`DELETE_ALL`].
    pub action: i32,
    /// Where, m.
    pub pose: Pose,
    /// Size, m (per shape).
    pub scale: Vector3,
    /// Colour.
    pub color: ColorRgba,
    /// How long RViz shows it without an update (zero: until replaced).
    pub lifetime: Duration,
    /// Whether it follows its frame.
    pub frame_locked: bool,
    /// Points of the shape (an arrow's tail and head).
    pub points: Vec<Point>,
    /// Per-point colours.
    pub colors: Vec<ColorRgba>,
    /// A texture's URI.
    pub texture_resource: String,
    /// An embedded texture.
    pub texture: CompressedImage,
    /// Texture coordinates per point.
    pub uv_coordinates: Vec<UvCoordinate>,
    /// The text of [`TEXT_VIEW_FACING`].
    pub text: String,
    /// A mesh's URI.
    pub mesh_resource: String,
    /// An embedded mesh.
    pub mesh_file: MeshFile,
    /// Whether a mesh keeps its own materials.
    pub mesh_use_embedded_materials: bool,
}
ros_type!(Marker, "visualization_msgs", "Marker");

/// `visualization_msgs/MarkerArray`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct MarkerArray {
    /// The markers, applied in order.
    pub markers: Vec<Marker>,
}
ros_type!(MarkerArray, "visualization_msgs", "MarkerArray");
