//! The differential-drive robot: integration, limits, slip and encoders.

use lidar_driver_sim::World;

/// Steps `world` `steps` times with constant wheel commands.
fn drive(world: &mut World, left_m_s: f64, right_m_s: f64, steps: usize) {
    for _ in 0..steps {
        world.step(left_m_s, right_m_s);
    }
}

#[test]
fn a_straight_drive_at_constant_wheel_speed_covers_the_known_distance() {
    let mut world = World::new(&common::scenario_with("")).expect("builds");
    // 10 s at 0.5 m/s from rest: 0.5 s ramp at 1 m/s^2 (0.125 m), then 9.5 s.
    drive(&mut world, 0.5, 0.5, 2000);
    let pose = world.robot_state().pose;
    assert!((pose.x_m - 4.875).abs() < 1e-9, "{pose:?}");
    assert!(
        pose.y_m.abs() < 1e-12 && pose.yaw_rad.abs() < 1e-12,
        "{pose:?}"
    );
    assert!((world.outcome().path_length_m - 4.875).abs() < 1e-9);
}

#[test]
fn a_spin_on_the_spot_turns_by_the_known_angle() {
    let mut world = World::new(&common::scenario_with("")).expect("builds");
    // 1 s at +-0.3 m/s on a 0.3 m base: 2 rad/s after a 0.3 s ramp (0.3 rad).
    drive(&mut world, -0.3, 0.3, 200);
    let pose = world.robot_state().pose;
    assert!((pose.yaw_rad - 1.7).abs() < 1e-9, "{pose:?}");
    assert!(pose.x_m.abs() < 1e-12 && pose.y_m.abs() < 1e-12, "{pose:?}");
}

#[test]
fn a_quarter_circle_arc_ends_where_geometry_says() {
    let mut world = World::new(&common::scenario_with("")).expect("builds");
    // Ramp up first, then measure an arc of radius 1 m at 0.5 m/s.
    drive(&mut world, 0.425, 0.575, 200);
    let before = world.robot_state().pose;
    let quarter_steps = (std::f64::consts::FRAC_PI_2 / 0.5 / 0.005).round() as usize;
    drive(&mut world, 0.425, 0.575, quarter_steps);
    let after = world.robot_state().pose;
    let turned = after.yaw_rad - before.yaw_rad;
    let chord = ((after.x_m - before.x_m).powi(2) + (after.y_m - before.y_m).powi(2)).sqrt();
    assert!(
        (chord - 2.0 * (turned / 2.0).sin()).abs() < 1e-9,
        "{chord} {turned}"
    );
}

#[test]
fn wheel_speeds_never_change_faster_than_the_acceleration_limit() {
    let mut world = World::new(&common::scenario_with("")).expect("builds");
    let limit = 1.0 * world.physics_dt_s();
    let mut last = [0.0, 0.0];
    for step in 0..400 {
        let command = if step < 200 { 1.0 } else { -1.0 };
        world.step(command, -command);
        let now = world.robot().measured_wheel_speeds_m_s();
        for wheel in 0..2 {
            assert!(
                (now[wheel] - last[wheel]).abs() <= limit + 1e-12,
                "step {step}"
            );
        }
        last = now;
    }
}

#[test]
fn commands_beyond_the_wheel_speed_limit_are_clamped() {
    let mut world = World::new(&common::scenario_with("")).expect("builds");
    drive(&mut world, 5.0, f64::NAN, 400);
    assert_eq!(world.robot().measured_wheel_speeds_m_s(), [1.0, 0.0]);
}

#[test]
fn slip_shortens_the_drive_while_the_encoders_report_the_wheels() {
    let text = common::BASE.replace(
        "max_accel_m_s2 = 1.0",
        "max_accel_m_s2 = 1.0\nslip_max_fraction = 0.2",
    );
    let scenario = lidar_driver_sim::Scenario::parse(&text, "slip.toml").expect("valid");
    let mut world = World::new(&scenario).expect("builds");
    drive(&mut world, 0.5, 0.5, 2000);
    let x = world.robot_state().pose.x_m;
    // Slip is uniform in [0, 0.2]: on average 10 % of the distance is lost.
    assert!(x < 0.95 * 4.875 && x > 0.85 * 4.875, "{x}");
    assert_eq!(world.robot().measured_wheel_speeds_m_s(), [0.5, 0.5]);
}

#[test]
fn encoder_noise_scatters_the_reported_speeds_around_the_true_ones() {
    let text = common::BASE.replace(
        "max_accel_m_s2 = 1.0",
        "max_accel_m_s2 = 1.0\nencoder_noise_std_m_s = 0.01",
    );
    let scenario = lidar_driver_sim::Scenario::parse(&text, "noise.toml").expect("valid");
    let mut world = World::new(&scenario).expect("builds");
    drive(&mut world, 0.5, 0.5, 200);
    let (mut sum, mut sum_sq, n) = (0.0, 0.0, 1000);
    for _ in 0..n {
        world.step(0.5, 0.5);
        let error = world.robot().measured_wheel_speeds_m_s()[0] - 0.5;
        sum += error;
        sum_sq += error * error;
    }
    let std = (sum_sq / n as f64).sqrt();
    assert!(
        (sum / n as f64).abs() < 0.002 && (std - 0.01).abs() < 0.002,
        "{std}"
    );
    // The true motion is not noisy.
    assert!((world.robot_state().v_m_s - 0.5).abs() < 1e-12);
}

mod common;
