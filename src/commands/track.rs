//! `dodger track`: the tracker over a recording, in lockstep, as fast as it
//! goes, one CSV row per track per scan.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::time::Instant;

use anyhow::{Context, Result};
use runtime::clock::s_to_ns;
use services::config::{OdometrySource, load};
use services::offline::{OfflineOptions, OfflineSummary, TrackedScan, track_recording};
use services::replay::Recording;

use super::InputError;
use crate::cli::{OfflineArgs, TrackArgs};

/// The CSV header of `dodger track`.
const HEADER: &str = "scan,time_s,id,state,moving,seen,x_odom_m,y_odom_m,x_sensor_m,y_sensor_m,\
vx_odom_m_s,vy_odom_m_s,vx_sensor_m_s,vy_sensor_m_s,radius_m";

/// Runs `dodger track`.
pub fn run(args: &TrackArgs) -> Result<()> {
    let (recording, options) = open(&args.offline)?;
    let file =
        File::create(&args.out).with_context(|| format!("cannot create {}", args.out.display()))?;
    let mut out = BufWriter::new(file);
    writeln!(out, "{HEADER}")?;
    let mut rows = 0usize;
    let mut write_error = None;
    let started = Instant::now();
    let summary = track_recording(recording, &options, |scan| {
        if write_error.is_none()
            && let Err(error) = write_rows(&mut out, scan, &mut rows)
        {
            write_error = Some(error);
        }
    })
    .map_err(|e| InputError(e.to_string()))?;
    let wall_s = started.elapsed().as_secs_f64();
    if let Some(error) = write_error {
        return Err(error).with_context(|| format!("cannot write {}", args.out.display()));
    }
    out.flush()
        .with_context(|| format!("cannot write {}", args.out.display()))?;
    print_run(&summary, &options, wall_s);
    println!("{rows} rows written to {}", args.out.display());
    Ok(())
}

/// The recording and how to track it, from the command's arguments. A
/// recording with no odometry is a sensor at rest, whatever the
/// configuration says.
pub(super) fn open(args: &OfflineArgs) -> Result<(Recording, OfflineOptions)> {
    let config = load(args.config.as_deref(), &args.settings)?;
    let recording = Recording::open(&args.log).map_err(|e| InputError(e.to_string()))?;
    println!("{}: {}", args.log.display(), recording.summary());
    let odometry = if recording.summary().odometry_samples == 0 {
        OdometrySource::None
    } else {
        config.lidar.odometry
    };
    let options = OfflineOptions {
        tracking: config.controller.tracking.clone(),
        robot: config.robot,
        odometry,
        odometry_gap_ns: s_to_ns(config.timing.odometry_timeout_ms * 1e-3),
    };
    Ok((recording, options))
}

/// Prints what a run did and how fast.
pub(super) fn print_run(summary: &OfflineSummary, options: &OfflineOptions, wall_s: f64) {
    if options.odometry == OdometrySource::None {
        println!("no odometry: tracked as a sensor at rest");
    }
    println!(
        "{} scans ({} faults) over {:.1} s of recording in {:.3} s: {:.0}x real time",
        summary.scans,
        summary.fault_scans,
        summary.duration_s,
        wall_s,
        summary.duration_s / wall_s.max(1e-9)
    );
}

fn write_rows(out: &mut impl Write, scan: &TrackedScan<'_>, rows: &mut usize) -> Result<()> {
    let time_s = scan.time_ns as f64 * 1e-9;
    for track in scan.tracks() {
        let sensor = scan.to_sensor(track.x_m, track.y_m);
        let velocity = scan.velocity_to_sensor(track.vx_m_s, track.vy_m_s);
        let (xs, ys) = sensor.map_or((f64::NAN, f64::NAN), |p| (p.x, p.y));
        let (vxs, vys) = velocity.map_or((f64::NAN, f64::NAN), |v| (v.x, v.y));
        writeln!(
            out,
            "{},{time_s:.6},{},{},{},{},{:.4},{:.4},{xs:.4},{ys:.4},{:.4},{:.4},{vxs:.4},{vys:.4},{:.4}",
            scan.index,
            track.id,
            track.track_state().name(),
            u8::from(track.is_moving()),
            u8::from(track.flags & ipc_types::TRACK_SEEN != 0),
            track.x_m,
            track.y_m,
            track.vx_m_s,
            track.vy_m_s,
            track.radius_m,
        )?;
        *rows += 1;
    }
    Ok(())
}
