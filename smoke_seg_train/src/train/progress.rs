//! An epoch's running loss and its progress display, and where an epoch stood when saved.

use std::time::Instant;

/// Where an epoch stood when a checkpoint within it was written: enough for `--resume` to
/// continue after its last batch with the numbers of an unbroken run (the model and optimiser
/// are in the same file; the epoch's random stream is replayed through the batches done).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PartialEpoch {
    pub epoch: usize,
    /// Batches (chunks of the epoch's draws) trained.
    pub batches_done: usize,
    /// The running sums of the epoch's loss and terms, weighted by images, and the images.
    pub loss_sum: f64,
    pub terms: Vec<(String, f64)>,
    pub images: usize,
    /// Training seconds of the epoch so far (the work a cut lost after the save not counted).
    pub seconds: f64,
}

/// An epoch's running loss and its progress display (a bar, or without a terminal a line
/// every tenth of the epoch).
pub(super) struct EpochProgress {
    bar: indicatif::ProgressBar,
    epochs: usize,
    batches: usize,
    /// The running sums and batches done; its `seconds` are those earlier processes spent on
    /// the epoch (0 for a new one).
    so_far: PartialEpoch,
    /// When this process began the epoch.
    started: Instant,
}

impl EpochProgress {
    /// A new epoch, or (`resumed`) one continued from a checkpoint within it.
    pub(super) fn new(epoch: usize, epochs: usize, batches: usize, resumed: Option<&PartialEpoch>) -> Self {
        let bar = indicatif::ProgressBar::new(batches as u64).with_style(
            indicatif::ProgressStyle::with_template("epoch {prefix} [{bar:30}] {pos}/{len} batches, {msg}, eta {eta}")
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        bar.set_prefix(format!("{epoch}/{epochs}"));
        let so_far = resumed.cloned().unwrap_or(PartialEpoch {
            epoch,
            batches_done: 0,
            loss_sum: 0.0,
            terms: Vec::new(),
            images: 0,
            seconds: 0.0,
        });
        bar.set_position(so_far.batches_done as u64);
        bar.reset_eta();
        EpochProgress { bar, epochs, batches, so_far, started: Instant::now() }
    }

    pub(super) fn seconds(&self) -> f64 {
        self.so_far.seconds + self.started.elapsed().as_secs_f64()
    }

    /// Whether batches of the epoch are left.
    pub(super) fn within(&self) -> bool {
        self.so_far.batches_done < self.batches
    }

    /// Where the epoch stands, for a checkpoint within it.
    pub(super) fn snapshot(&self) -> PartialEpoch {
        PartialEpoch { seconds: self.seconds(), ..self.so_far.clone() }
    }

    pub(super) fn add(&mut self, loss: f64, terms: &[(&str, f64)], images: usize) {
        let s = &mut self.so_far;
        s.loss_sum += loss * images as f64;
        s.images += images;
        for (i, (name, x)) in terms.iter().enumerate() {
            if s.terms.len() <= i {
                s.terms.push((name.to_string(), 0.0));
            }
            s.terms[i].1 += x * images as f64;
        }
    }

    pub(super) fn mean(&self) -> f64 {
        self.so_far.loss_sum / self.so_far.images.max(1) as f64
    }

    pub(super) fn batch_done(&mut self) {
        self.so_far.batches_done += 1;
        self.bar.set_message(format!("loss {:.4}", self.mean()));
        self.bar.inc(1);
        let (done, epoch) = (self.so_far.batches_done, self.so_far.epoch);
        if self.bar.is_hidden() && (done.is_multiple_of(self.batches.div_ceil(10).max(1)) || done == self.batches) {
            eprintln!("epoch {epoch}/{}: batch {done}/{}, loss {:.4}", self.epochs, self.batches, self.mean());
        }
    }

    /// The epoch's mean loss, mean terms and training seconds.
    pub(super) fn finish(self) -> EpochTrained {
        self.bar.finish_and_clear();
        let seconds = self.seconds();
        let n = self.so_far.images.max(1) as f64;
        let terms = self.so_far.terms.into_iter().map(|(k, v)| (k, v / n)).collect();
        EpochTrained { loss: self.so_far.loss_sum / n, terms, seconds }
    }
}

/// What an epoch's training gave: its mean loss and terms, and its training seconds (in all
/// the processes that trained it).
pub struct EpochTrained {
    pub loss: f64,
    pub terms: Vec<(String, f64)>,
    pub seconds: f64,
}
