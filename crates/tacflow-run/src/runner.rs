//! The ordered parallel runner: sequences of frames tracked on N jobs, their rows and notes put
//! back in stream order.
//!
//! Three ways to use N jobs, picked by the run:
//! - several sequences (videos, recordings, `--per-source` folders): N at a time, each job
//!   decoding and tracking its own sequence;
//! - one sequence matched frame by frame against the reference (no tracking): N trackers of
//!   one calibration take frames in turn from a [`tacflow_io::SharedSource`], each decoding
//!   the frame it takes on its own thread;
//! - one tracked sequence (each frame starts from the last): one tracker, with up to
//!   [`tacflow_io::source::MAX_DECODE_WORKERS`] decode workers reading ahead.
//!
//! Whichever way, the events come out as they would from one job, in the same order; only
//! the timing fields differ, as they do from run to run. Jobs hand their events to the writer
//! (the caller's thread) in batches, through one reorder buffer ([`Reorder`]).

use std::collections::{BTreeMap, VecDeque};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{mpsc, Mutex};

use tacflow::{MarkerTracker, SensorScale, TactileFrame, TrackerConfig};
use tacflow_io::{Frame, Shared, SharedDecoder, SharedSource};

use crate::error::{Result, RunError};
use crate::losses::{loss_note, Losses};
use crate::reference::{acquire, ReferenceSource, ReferenceSpec};
use crate::row::{record, RowOptions};
use crate::scale::ScaleSpec;
use crate::spec::SourceSpec;

/// What a run writes, in order.
#[derive(Clone, Debug, PartialEq)]
pub enum Event {
    /// A row (a JSON line or CSV row, the header included), without its line end.
    Row(String),
    /// A message for the user: a skipped frame, a gap, a sequence's losses, a backend notice.
    Note(String),
    /// The rows so far should reach the reader now (a live source's rows go out as they come).
    Flush,
}

/// Everything a run needs.
#[derive(Clone, Debug)]
pub struct RunConfig {
    /// What to read and how to decode it.
    pub source: SourceSpec,
    /// Each sequence's reference. A reference file is left out of folders and patterns.
    pub reference: ReferenceSpec,
    /// The trackers' configuration (backend, tracking).
    pub tracker: TrackerConfig,
    /// The mm scale of the rows.
    pub scale: ScaleSpec,
    /// How rows are written.
    pub rows: RowOptions,
    /// Parallel jobs, at least 1. One job does all the work, decoding included, on the
    /// caller's thread.
    pub jobs: usize,
    /// Each source argument is a sequence of its own (images too).
    pub per_source: bool,
}

impl RunConfig {
    /// A run of `source` on one job, from its first frame, tracked on the CPU, JSON rows.
    pub fn new(source: SourceSpec) -> Self {
        Self {
            source,
            reference: ReferenceSpec::default(),
            tracker: TrackerConfig::default(),
            scale: ScaleSpec::None,
            rows: RowOptions::default(),
            jobs: 1,
            per_source: false,
        }
    }
}

/// Events a job hands the writer at once. Each hand-over can wake the writer, which then takes
/// a core from a job for a moment: one a frame cost an untracked two-job run about 5 % of its
/// time in the scheduler (`perf record`: futex wake-ups and task switches; 0.08 s of system
/// time against 0.01 s), 32 cut the wake-ups 32-fold. Rows of files and recordings wait for
/// the writer's order anyway; a live source is one job whose rows go over one at a time.
pub const WRITER_BATCH: usize = 32;

/// Decode workers that mean "decode on the job's own thread" (a camera still gets its worker,
/// which keeps the newest frame).
const INLINE_DECODE: usize = 0;

/// Opens a tracker calibrated on `reference` (named `reference_name` in messages). A GPU
/// failure is [`RunError::OpenBackend`], not a problem of the reference.
pub fn open_tracker(
    reference: &tacflow::RgbImage,
    reference_name: &str,
    config: &TrackerConfig,
) -> Result<MarkerTracker> {
    MarkerTracker::from_image(reference, config).map_err(|e| {
        if e.is_backend() {
            RunError::OpenBackend {
                backend: match config.backend {
                    tacflow::BackendChoice::Auto => "auto",
                    _ => "gpu",
                },
                source: Box::new(e),
            }
        } else {
            RunError::Calibrate {
                reference: reference_name.to_string(),
                source: Box::new(e),
            }
        }
    })
}

/// Runs `config`, handing every event to `sink` on this thread, in order.
pub fn run(config: &RunConfig, sink: &mut dyn FnMut(Event) -> Result<()>) -> Result<()> {
    config.scale.validate()?;
    if let Some(header) = config.rows.header() {
        sink(Event::Row(header))?;
    }
    let mut source = config.source.clone();
    if let ReferenceSpec::File(p) = &config.reference {
        source.exclude.get_or_insert_with(|| p.clone());
    }
    source.validate()?;
    let reference = config.reference.resolve(source.decode_options())?;
    let run = Run { config, reference };
    let seqs = source.sequences(config.per_source);
    let live = source.is_live();
    let jobs = config.jobs.max(1);
    if seqs.len() > 1 && jobs > 1 {
        run.sequences(&seqs, jobs, sink)
    } else if seqs.len() == 1 && !config.tracker.track_sequence && jobs > 1 && !live {
        run.untracked_frames(&seqs[0], jobs, sink)
    } else {
        // One job: everything on this thread; more: decoding ahead on `jobs` workers.
        let decode_workers = if jobs == 1 {
            INLINE_DECODE
        } else {
            jobs.min(tacflow_io::source::MAX_DECODE_WORKERS)
        };
        for seq in &seqs {
            run.sequence(seq, decode_workers, &mut |e| {
                let row = matches!(e, Event::Row(_));
                sink(e)?;
                if live && row {
                    sink(Event::Flush)?;
                }
                Ok(())
            })?;
        }
        Ok(())
    }
}

/// What every sequence of a run shares.
struct Run<'a> {
    config: &'a RunConfig,
    reference: ReferenceSource,
}

/// A sequence's tracker and mm scale, once its reference is known.
struct Calibrated {
    tracker: MarkerTracker,
    scale: Option<SensorScale>,
    /// The frames read for the reference, still to be processed.
    pending: VecDeque<Frame>,
}

impl Run<'_> {
    /// The tracker of a sequence, from its reference; the notes of losses on the way and a
    /// backend notice go to `note`.
    fn calibrate(
        &self,
        source: &mut dyn Iterator<Item = tacflow_io::Result<tacflow_io::Item>>,
        description: &str,
        losses: &mut Losses,
        note: &mut dyn FnMut(String) -> Result<()>,
    ) -> Result<Calibrated> {
        let reference = acquire(&self.reference, source, description, losses, &mut |item| {
            note(loss_note(item).unwrap_or_default())
        })?;
        let tracker = open_tracker(&reference.image, &reference.name, &self.config.tracker)?;
        if let Some(notice) = tracker.backend_notice() {
            note(format!("notice: {notice}"))?;
        }
        Ok(Calibrated {
            scale: self
                .config
                .scale
                .scale(reference.image.width())
                .map_err(|e| RunError::Scale(Box::new(e)))?,
            tracker,
            pending: reference.frames,
        })
    }

    /// The row of one processed frame.
    fn row(&self, frame: &Frame, result: &TactileFrame, scale: Option<&SensorScale>) -> String {
        let rows = self.config.rows;
        rows.line(&record(&frame.info, result, rows.markers, scale))
    }

    /// Tracks `frame` into `result`.
    fn process(
        tracker: &mut MarkerTracker,
        frame: &Frame,
        result: &mut TactileFrame,
    ) -> Result<()> {
        tracker
            .process_into(
                frame.image.width(),
                frame.image.height(),
                frame.image.as_raw(),
                result,
            )
            .map_err(|source| RunError::Process {
                frame: frame.info.name.clone(),
                source: Box::new(source),
            })
    }

    /// One sequence, frame after frame, on this thread.
    fn sequence(
        &self,
        spec: &SourceSpec,
        decode_workers: usize,
        emit: &mut dyn FnMut(Event) -> Result<()>,
    ) -> Result<()> {
        let mut source = spec.open_with_workers(decode_workers)?;
        let description = source.description().to_string();
        for n in source.notes() {
            emit(Event::Note(format!("{description}: {n}")))?;
        }
        let mut losses = Losses::default();
        let Calibrated {
            mut tracker,
            scale,
            mut pending,
        } = self.calibrate(&mut source, &description, &mut losses, &mut |n| {
            emit(Event::Note(n))
        })?;
        let mut result = TactileFrame::default();
        loop {
            let frame = match pending.pop_front() {
                Some(f) => f,
                None => match losses.next_frame(&mut source, &mut |item| {
                    emit(Event::Note(loss_note(item).unwrap_or_default()))
                })? {
                    Some(f) => f,
                    None => break,
                },
            };
            Self::process(&mut tracker, &frame, &mut result)?;
            emit(Event::Row(self.row(&frame, &result, scale.as_ref())))?;
        }
        if let Some(n) = losses.closing_note(&description) {
            emit(Event::Note(n))?;
        }
        Ok(())
    }

    /// One sequence without tracking: every frame is matched against the reference alone, so
    /// `jobs` trackers take frames in turn from the shared source, each decoding the frame it
    /// takes on its own thread (where it then tracks it); events are written in stream order.
    fn untracked_frames(
        &self,
        spec: &SourceSpec,
        jobs: usize,
        sink: &mut dyn FnMut(Event) -> Result<()>,
    ) -> Result<()> {
        let source = spec.open_shared()?;
        let description = source.description().to_string();
        for n in source.notes() {
            sink(Event::Note(format!("{description}: {n}")))?;
        }
        // Calibration's own count is not used: the shared source counts every loss, those
        // before the reference frames included, for the closing note.
        let mut calibration_losses = Losses::default();
        let mut calibration_decoder = source.decoder();
        // Calibration stops before the end (or fails there: too few reference frames), so
        // the end is never one of these items.
        let mut items = std::iter::from_fn(|| match source.next(&mut calibration_decoder)? {
            Shared::Item { item, .. } => Some(item),
            Shared::End { .. } => None,
        });
        // Before any row: notes are written as they come.
        let Calibrated {
            tracker,
            scale,
            pending,
        } = self.calibrate(
            &mut items,
            &description,
            &mut calibration_losses,
            &mut |n| sink(Event::Note(n)),
        )?;
        // The other jobs' trackers take the first one's calibration: the reference is not
        // calibrated again, once a job, on this thread while the jobs wait.
        let mut trackers = Vec::with_capacity(jobs);
        for _ in 1..jobs {
            trackers.push(
                tracker
                    .with_same_calibration(&self.config.tracker)
                    .map_err(|e| RunError::SameCalibration(Box::new(e)))?,
            );
        }
        trackers.push(tracker);
        // Events by their place: the reference frames' rows first, then one event (a row, a
        // note or an error) per stream item, then the closing note.
        let first = pending.len() as u64;
        let taken = source.position();
        let place = |position: u64| first + position - taken;
        let (done_tx, done_rx) = mpsc::channel::<Vec<Placed>>();
        let pending = Mutex::new(pending.into_iter().enumerate());
        std::thread::scope(|s| -> Result<()> {
            for mut tracker in trackers {
                let (done_tx, pending, source) = (done_tx.clone(), &pending, &source);
                let (scale, description) = (scale.as_ref(), &description);
                s.spawn(move || {
                    let mut result = TactileFrame::default();
                    let mut decoder = source.decoder();
                    let mut batch = Batch::new(&done_tx, WRITER_BATCH);
                    loop {
                        // The reference frames first, then the shared source's.
                        let next = pending.lock().ok().and_then(|mut p| p.next());
                        let (at, index, frame) = match next {
                            Some((k, frame)) => (k as u64, k as u64, frame),
                            None => match take_shared(source, &mut decoder, description) {
                                Some(Taken::Frame {
                                    position,
                                    index,
                                    frame,
                                }) => (place(position), index, frame),
                                // A note, the closing note or a read error: the stream
                                // gives nothing after the last two.
                                Some(Taken::Event { position, event }) => {
                                    if !batch.push(Placed::at(0, place(position), event)) {
                                        return;
                                    }
                                    continue;
                                }
                                None => {
                                    batch.send();
                                    return;
                                }
                            },
                        };
                        let r = Self::process(&mut tracker, &frame, &mut result).map(|()| {
                            // The frame's place in the sequence, as one tracker counts.
                            result.index = index;
                            Event::Row(self.row(&frame, &result, scale))
                        });
                        if !batch.push(Placed::at(0, at, r)) {
                            return;
                        }
                    }
                });
            }
            drop(done_tx);
            Reorder::default().write(done_rx, sink)
        })
    }

    /// Several sequences, `jobs` at a time; events sequence by sequence in argument order.
    fn sequences(
        &self,
        seqs: &[SourceSpec],
        jobs: usize,
        sink: &mut dyn FnMut(Event) -> Result<()>,
    ) -> Result<()> {
        let next = AtomicUsize::new(0);
        let abort = AtomicBool::new(false);
        let (done_tx, done_rx) = mpsc::channel::<Vec<Placed>>();
        std::thread::scope(|s| -> Result<()> {
            for _ in 0..jobs.min(seqs.len()) {
                let (done_tx, next, abort) = (done_tx.clone(), &next, &abort);
                s.spawn(move || loop {
                    let lane = next.fetch_add(1, Ordering::SeqCst);
                    if lane >= seqs.len() || abort.load(Ordering::SeqCst) {
                        return;
                    }
                    // Each job decodes its own frames: the jobs already fill the cores. Its
                    // events go to the writer in batches, the last when the sequence ends; a
                    // live stream (stdin) hands each over as it comes.
                    let size = if seqs[lane].is_live() {
                        1
                    } else {
                        WRITER_BATCH
                    };
                    let mut batch = Batch::new(&done_tx, size);
                    let mut place = 0u64;
                    let r = self.sequence(&seqs[lane], INLINE_DECODE, &mut |e| {
                        place += 1;
                        if batch.push(Placed::at(lane, place - 1, Ok(e))) {
                            Ok(())
                        } else {
                            Err(RunError::Spec("the output was closed".into()))
                        }
                    });
                    if let Err(e) = r {
                        batch.push(Placed::at(lane, place, Err(e)));
                        place += 1;
                    }
                    batch.push(Placed::end(lane, place));
                    batch.send();
                });
            }
            drop(done_tx);
            let result = Reorder::default().write(done_rx, sink);
            if result.is_err() {
                abort.store(true, Ordering::SeqCst);
            }
            result
        })
    }
}

/// An event at its place in the output: lane (the sequence's position in the run), then
/// place in the lane. `None` ends its lane.
struct Placed {
    lane: usize,
    place: u64,
    event: Option<Result<Event>>,
}

impl Placed {
    fn at(lane: usize, place: u64, event: Result<Event>) -> Self {
        Self {
            lane,
            place,
            event: Some(event),
        }
    }

    fn end(lane: usize, place: u64) -> Self {
        Self {
            lane,
            place,
            event: None,
        }
    }
}

/// A job's events on their way to the writer, sent `size` at a time.
struct Batch<'a> {
    tx: &'a mpsc::Sender<Vec<Placed>>,
    events: Vec<Placed>,
    size: usize,
}

impl<'a> Batch<'a> {
    fn new(tx: &'a mpsc::Sender<Vec<Placed>>, size: usize) -> Self {
        Self {
            tx,
            events: Vec::with_capacity(size),
            size,
        }
    }

    /// Adds an event, sending the batch when full; false once the writer has gone.
    fn push(&mut self, e: Placed) -> bool {
        self.events.push(e);
        self.events.len() < self.size || self.send()
    }

    /// Sends what is waiting; false once the writer has gone.
    fn send(&mut self) -> bool {
        let full = std::mem::replace(&mut self.events, Vec::with_capacity(self.size));
        self.tx.send(full).is_ok()
    }
}

/// The writer's reorder buffer: events come in any order, go out lane by lane and place by
/// place, each lane closed by its end.
#[derive(Default)]
struct Reorder {
    waiting: BTreeMap<(usize, u64), Option<Result<Event>>>,
    lane: usize,
    place: u64,
}

impl Reorder {
    /// Writes the events of `rx` in order until every job has gone; the first error (a job's
    /// or the sink's) ends the run.
    fn write(
        mut self,
        rx: mpsc::Receiver<Vec<Placed>>,
        sink: &mut dyn FnMut(Event) -> Result<()>,
    ) -> Result<()> {
        for p in rx.into_iter().flatten() {
            self.waiting.insert((p.lane, p.place), p.event);
            while let Some(e) = self.waiting.remove(&(self.lane, self.place)) {
                match e {
                    Some(e) => {
                        sink(e?)?;
                        self.place += 1;
                    }
                    None => {
                        self.lane += 1;
                        self.place = 0;
                    }
                }
            }
        }
        Ok(())
    }
}

/// What an untracked job takes from the shared source.
enum Taken {
    /// A frame to track: its stream position and its index in the sequence.
    Frame {
        position: u64,
        index: u64,
        frame: Frame,
    },
    /// What to write at a stream position instead of a row: a loss note, the closing note, or
    /// a read error.
    Event { position: u64, event: Result<Event> },
}

/// What an untracked job takes next from the shared source; None when it has ended.
fn take_shared(
    source: &SharedSource,
    decoder: &mut SharedDecoder,
    description: &str,
) -> Option<Taken> {
    match source.next(decoder)? {
        Shared::End {
            position,
            skipped,
            gaps,
        } => Losses { skipped, gaps }
            .closing_note(description)
            .map(|n| Taken::Event {
                position,
                event: Ok(Event::Note(n)),
            }),
        Shared::Item {
            position,
            frames_before,
            item,
        } => Some(match item {
            Ok(tacflow_io::Item::Frame(frame)) => Taken::Frame {
                position,
                index: frames_before,
                frame,
            },
            Ok(item) => Taken::Event {
                position,
                event: loss_note(&item)
                    .map(Event::Note)
                    .ok_or_else(|| RunError::Spec("a loss without a note".into())),
            },
            Err(e) => Taken::Event {
                position,
                event: Err(e.into()),
            },
        }),
    }
}
