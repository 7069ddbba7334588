//! `dodger eval tracking`: the tracker over a recording (as `dodger track`
//! runs it), scored with CLEAR MOT against the recording's annotated people.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use ipc_types::MotionState;
use services::offline::clear_mot::{
    ClearMot, FrameMatch, IdSwitchRule, Matching, Person, Protocol, Scores, people_per_scan,
};
use services::offline::track_recording;

use super::InputError;
use crate::cli::{EvalTrackingArgs, IdSwitchArg, MatchingArg, ScoredTracks};
use crate::plot::tracking::{FramePoints, TrackingFigure};

/// One scan's scored tracks, in the laser frame.
struct ScanEstimates {
    record_time_ns: u64,
    tracks: Vec<Person>,
}

/// Runs `dodger eval tracking`.
pub fn tracking(args: &EvalTrackingArgs) -> Result<()> {
    let protocol = protocol(args)?;
    let (recording, options) = super::track::open(&args.offline)?;
    let mut people = recording.people().to_vec();
    if let Some(id) = args.person {
        people.retain(|p| p.id == id);
    }
    if people.is_empty() {
        return Err(InputError(format!(
            "{}: no annotated people (topics of type leg_tracker/Person){}",
            args.offline.log.display(),
            args.person
                .map_or_else(String::new, |id| format!(" with id {id}"))
        ))
        .into());
    }
    let mut scans = Vec::new();
    let started = Instant::now();
    let summary = track_recording(recording, &options, |scan| {
        let tracks = scan.people_in_sensor_frame(|state| scored(args.score, state));
        scans.push(ScanEstimates {
            record_time_ns: scan.record_time_ns,
            tracks,
        });
    })
    .map_err(|e| InputError(e.to_string()))?;
    let wall_s = started.elapsed().as_secs_f64();
    scans.sort_by_key(|s| s.record_time_ns);

    let times_ns: Vec<u64> = scans.iter().map(|s| s.record_time_ns).collect();
    let mut mot = ClearMot::new(protocol);
    let mut frames = Vec::with_capacity(scans.len());
    let mut dump = args.dump.as_deref().map(Dump::create).transpose()?;
    let first_ns = times_ns.first().copied().unwrap_or(0);
    for (index, (truth, scan)) in people_per_scan(&people, &times_ns)
        .iter()
        .zip(&scans)
        .enumerate()
    {
        let matches = mot.frame(truth, &scan.tracks);
        if let Some(dump) = &mut dump {
            let time_s = scan.record_time_ns.saturating_sub(first_ns) as f64 * 1e-9;
            dump.frame(
                index,
                time_s,
                mot.counted_truth(),
                mot.counted_tracks(),
                &matches,
            )?;
        }
        if args.plot.is_some() {
            frames.push(FramePoints::new(truth, &scan.tracks, &matches));
        }
    }
    if let Some(dump) = dump {
        dump.finish()?;
    }
    let scores = mot.scores();
    if args.json {
        print_json(&scores, &protocol, args)?;
    } else {
        super::track::print_run(&summary, &options, wall_s);
        print_text(&scores, &protocol, args);
    }
    if let Some(path) = &args.plot {
        let title = format!(
            "{}: MOTA {:.1} %, MOTP {:.3} m",
            args.offline
                .log
                .file_name()
                .map_or_else(String::new, |n| n.to_string_lossy().into_owned()),
            100.0 * scores.mota(),
            scores.motp_m()
        );
        crate::plot::render(path, (1000, 900), &TrackingFigure::new(&frames, &title))?;
        if !args.json {
            println!("figure written to {}", path.display());
        }
    }
    Ok(())
}

/// The protocol the arguments ask for; the authors' by default.
fn protocol(args: &EvalTrackingArgs) -> Result<Protocol> {
    if !(args.gate_m.is_finite() && args.gate_m > 0.0) {
        bail!(InputError(format!(
            "--gate-m {}: must be a distance above 0 m",
            args.gate_m
        )));
    }
    let name = args.offline.log.to_string_lossy();
    let window_deg = match (&args.window_deg, args.no_window) {
        (_, true) => None,
        (Some(w), false) => {
            let (from, to) = (w[0], w[1]);
            if !(from.is_finite() && to.is_finite() && from < to) {
                bail!(InputError(format!(
                    "--window-deg {from},{to}: the first bearing must be below the second"
                )));
            }
            Some((from, to))
        }
        (None, false) => Protocol::authors_window_deg(&name),
    };
    Ok(Protocol {
        gate_m: args.gate_m,
        matching: match args.matching {
            MatchingArg::Keep => Matching::KeepThenOptimal,
            MatchingArg::Optimal => Matching::Optimal,
        },
        id_switch: match args.id_switch {
            IdSwitchArg::Either => IdSwitchRule::Either,
            IdSwitchArg::Person => IdSwitchRule::Person,
        },
        ..Protocol::authors(window_deg)
    })
}

/// Whether a track in `state` is scored as a person.
fn scored(which: ScoredTracks, state: MotionState) -> bool {
    match which {
        ScoredTracks::Moving => state == MotionState::Moving,
        ScoredTracks::Walkers => state != MotionState::Static,
        ScoredTracks::All => true,
    }
}

fn window_text(protocol: &Protocol) -> String {
    protocol.bearing_window_rad.map_or_else(
        || "all bearings".to_owned(),
        |(a, b)| {
            format!(
                "bearings {:.0} to {:.0} deg",
                a.to_degrees(),
                b.to_degrees()
            )
        },
    )
}

fn print_text(scores: &Scores, protocol: &Protocol, args: &EvalTrackingArgs) {
    println!(
        "CLEAR MOT ({:?} tracks, gate {} m, {:?} matching, {:?} switches, {}):",
        args.score,
        protocol.gate_m,
        protocol.matching,
        protocol.id_switch,
        window_text(protocol)
    );
    println!(
        "  MOTA {:.1} %  MOTP {:.3} m  recall {:.1} %  precision {:.1} %",
        100.0 * scores.mota(),
        scores.motp_m(),
        100.0 * scores.recall(),
        100.0 * scores.precision()
    );
    println!(
        "  {} annotated people in {} frames: {} matches ({} identity switches), {} misses, {} false positives",
        scores.objects,
        scores.frames,
        scores.matches,
        scores.id_switches,
        scores.misses,
        scores.false_positives
    );
}

fn print_json(scores: &Scores, protocol: &Protocol, args: &EvalTrackingArgs) -> Result<()> {
    let json = serde_json::json!({
        "log": args.offline.log,
        "scored": format!("{:?}", args.score).to_lowercase(),
        "gate_m": protocol.gate_m,
        "window": window_text(protocol),
        "mota": scores.mota(),
        "motp_m": scores.motp_m(),
        "recall": scores.recall(),
        "precision": scores.precision(),
        "objects": scores.objects,
        "frames": scores.frames,
        "matches": scores.matches,
        "id_switches": scores.id_switches,
        "misses": scores.misses,
        "false_positives": scores.false_positives,
    });
    println!("{}", serde_json::to_string_pretty(&json)?);
    Ok(())
}

/// The CSV of `--dump`: one row per matched pair, missed person and false
/// positive of every frame, in the laser frame, after the field-of-view window.
struct Dump {
    path: PathBuf,
    out: BufWriter<File>,
}

impl Dump {
    fn create(path: &Path) -> Result<Self> {
        let file =
            File::create(path).with_context(|| format!("cannot create {}", path.display()))?;
        let mut dump = Self {
            path: path.to_owned(),
            out: BufWriter::new(file),
        };
        dump.write(format_args!(
            "scan,record_time_s,kind,track_id,person_id,x_m,y_m,distance_m\n"
        ))?;
        Ok(dump)
    }

    fn write(&mut self, row: std::fmt::Arguments<'_>) -> Result<()> {
        self.out
            .write_fmt(row)
            .with_context(|| format!("cannot write {}", self.path.display()))
    }

    /// The rows of one frame: its counted people and tracks and their matches.
    fn frame(
        &mut self,
        scan: usize,
        time_s: f64,
        truth: &[Person],
        tracks: &[Person],
        matches: &[FrameMatch],
    ) -> Result<()> {
        for m in matches {
            let kind = if m.switch { "switch" } else { "match" };
            let d = (m.track.x_m - m.truth.x_m).hypot(m.track.y_m - m.truth.y_m);
            self.write(format_args!(
                "{scan},{time_s:.3},{kind},{},{},{:.3},{:.3},{d:.3}\n",
                m.track.id, m.truth.id, m.track.x_m, m.track.y_m
            ))?;
        }
        for p in truth
            .iter()
            .filter(|p| matches.iter().all(|m| m.truth.id != p.id))
        {
            self.write(format_args!(
                "{scan},{time_s:.3},miss,,{},{:.3},{:.3},\n",
                p.id, p.x_m, p.y_m
            ))?;
        }
        for t in tracks
            .iter()
            .filter(|t| matches.iter().all(|m| m.track.id != t.id))
        {
            self.write(format_args!(
                "{scan},{time_s:.3},fp,{},,{:.3},{:.3},\n",
                t.id, t.x_m, t.y_m
            ))?;
        }
        Ok(())
    }

    fn finish(mut self) -> Result<()> {
        self.out
            .flush()
            .with_context(|| format!("cannot write {}", self.path.display()))
    }
}
