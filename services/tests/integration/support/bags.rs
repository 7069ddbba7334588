//! Test helpers for the replay readers: the messages of small ROS 1 bags
//! (written by the library's `BagWriter`), so that bad-input tests need no
//! data files.

pub use services::replay::bag_writer::BagWriter;

/// MD5 of `sensor_msgs/LaserScan`.
pub const LASER_SCAN_MD5: &str = "90c7ef2dc6895d81024acba2ac42f369";
/// MD5 of `nav_msgs/Odometry`.
pub const ODOMETRY_MD5: &str = "cd5e73d190d741a2f92e81eda573aca7";
/// MD5 of `tf2_msgs/TFMessage`.
pub const TF_MESSAGE_MD5: &str = "94810edda583a504dfda3829e70d7eec";

fn string(out: &mut Vec<u8>, text: &str) {
    out.extend_from_slice(&(text.len() as u32).to_le_bytes());
    out.extend_from_slice(text.as_bytes());
}

fn header(out: &mut Vec<u8>, stamp_ns: u64, frame: &str) {
    out.extend_from_slice(&0u32.to_le_bytes());
    out.extend_from_slice(&((stamp_ns / 1_000_000_000) as u32).to_le_bytes());
    out.extend_from_slice(&((stamp_ns % 1_000_000_000) as u32).to_le_bytes());
    string(out, frame);
}

fn f64s(out: &mut Vec<u8>, values: &[f64]) {
    for value in values {
        out.extend_from_slice(&value.to_le_bytes());
    }
}

/// The quaternion `(x, y, z, w)` of a rotation by `yaw_rad` about z.
fn quaternion(yaw_rad: f64) -> [f64; 4] {
    [0.0, 0.0, (yaw_rad / 2.0).sin(), (yaw_rad / 2.0).cos()]
}

/// A serialised `sensor_msgs/LaserScan`: 0.01 rad steps from -0.5 rad, 0.1 s period,
/// ranges 0.1 to 10 m, two intensities.
pub fn laser_scan_message(stamp_ns: u64, frame: &str, ranges_m: &[f32]) -> Vec<u8> {
    let mut out = Vec::new();
    header(&mut out, stamp_ns, frame);
    let step = 0.01f32;
    let angle_min = -0.5f32;
    let angle_max = angle_min + step * ranges_m.len().saturating_sub(1) as f32;
    for value in [angle_min, angle_max, step, 1e-4, 0.1, 0.1, 10.0] {
        out.extend_from_slice(&value.to_le_bytes());
    }
    out.extend_from_slice(&(ranges_m.len() as u32).to_le_bytes());
    for range in ranges_m {
        out.extend_from_slice(&range.to_le_bytes());
    }
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&[0; 8]);
    out
}

/// A serialised `nav_msgs/Odometry` of `base_link` in `odom`.
pub fn odometry_message(
    stamp_ns: u64,
    x_m: f64,
    y_m: f64,
    yaw_rad: f64,
    v_m_s: f64,
    omega: f64,
) -> Vec<u8> {
    let mut out = Vec::new();
    header(&mut out, stamp_ns, "odom");
    string(&mut out, "/base_link");
    f64s(&mut out, &[x_m, y_m, 0.0]);
    f64s(&mut out, &quaternion(yaw_rad));
    f64s(&mut out, &[0.0; 36]);
    f64s(&mut out, &[v_m_s, 0.0, 0.0, 0.0, 0.0, omega]);
    f64s(&mut out, &[0.0; 36]);
    out
}

/// A serialised `tf2_msgs/TFMessage` with one transform.
pub fn transform_message(parent: &str, child: &str, x_m: f64, y_m: f64, yaw_rad: f64) -> Vec<u8> {
    let mut out = Vec::new();
    out.extend_from_slice(&1u32.to_le_bytes());
    header(&mut out, 0, parent);
    string(&mut out, child);
    f64s(&mut out, &[x_m, y_m, 0.0]);
    f64s(&mut out, &quaternion(yaw_rad));
    out
}

/// 1 m, +inf, NaN, 0 m) stamped 0.97, 1.07 and 1.17 s and recorded 30 ms later; in two chunks.
pub fn small_bag() -> Vec<u8> {
    let ranges = [1.0, f32::INFINITY, f32::NAN, 0.0];
    let mut bag = BagWriter::new();
    bag.connection(0, "/tf", "tf2_msgs/TFMessage", TF_MESSAGE_MD5)
        .message(
            0,
            900_000_000,
            &transform_message("/base_link", "laser", 0.5, -0.25, 0.5),
        )
        .connection(1, "/scan", "sensor_msgs/LaserScan", LASER_SCAN_MD5)
        .connection(2, "/odom", "nav_msgs/Odometry", ODOMETRY_MD5);
    for step in 0..7u64 {
        let time_ns = 950_000_000 + step * 50_000_000;
        bag.message(
            2,
            time_ns,
            &odometry_message(time_ns, 0.1 * step as f64, 0.0, 0.0, 1.0, 0.0),
        );
        if step % 2 == 1 {
            // Scans are recorded 30 ms after their stamp, as drivers do.
            let stamp_ns = time_ns - 30_000_000;
            bag.message(1, time_ns, &laser_scan_message(stamp_ns, "laser", &ranges));
        }
        if step == 3 {
            bag.end_chunk();
        }
    }
    bag.bytes()
}
