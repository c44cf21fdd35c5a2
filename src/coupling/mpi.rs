//! Gauss-point evaluation over MPI ranks (cargo feature `mpi`, rsmpi).
//!
//! `mpirun -n N fexdem couple PROBLEM --out DIR` runs the same coupled
//! problem as the threaded run, with the RVE Gauss points split over the
//! N ranks. The design is deliberately simple:
//!
//! * **Redundant FEM.** Every rank reads the problem, consolidates the base
//!   RVE of each `rve` material, and runs the whole (small) FEM solve:
//!   assembly, Newton iterations, step cuts. Classical Gauss points
//!   (elastic, Drucker–Prager) are evaluated on every rank.
//! * **Contiguous blocks.** The RVE Gauss points, numbered `0..n` in global
//!   Gauss-point order (element by element, quadrature order), are split into
//!   contiguous blocks: rank r owns `[r n / N, (r + 1) n / N)`. A rank holds
//!   the RVEs of its block only (memory per rank: the base RVEs plus
//!   n / N RVEs and their trial clones); the other Gauss points are
//!   proxies without an RVE. Inside a rank the block is evaluated by the
//!   solver's rayon Gauss-point pass (`--threads`).
//! * **All-gather of the answers.** The solver's Gauss-point pass (the
//!   prepass before each assembly, see `Model::gauss_point_prepass`) calls
//!   `trial` once on every Gauss point: an owned point runs its RVE, a proxy
//!   only records its strain increment. When the last of the n calls has
//!   returned, the ranks exchange the answers (`MPI_Allgatherv` of f64
//!   blocks: ok flag, message length, stress (6), tangent (36) per point,
//!   then an all-gather of the error messages); the assembly that follows
//!   asks every point again with the same increment and gets the owner's
//!   answer. Every rank therefore assembles the identical system in element
//!   order, whatever the rank count.
//! * **Commit and revert** are local: only the owner keeps the RVE state.
//!   After the n-th commit (or restore) the committed stress and the
//!   diagnostics of every point are all-gathered (for the VTU and the
//!   stress–strain table), and the committed RVEs of the snapshot Gauss
//!   points are sent to rank 0.
//! * **Only rank 0 writes the output directory.** The other ranks run the
//!   same driver into a private scratch directory in the system temporary
//!   directory (their copy of the tables and VTU files, removed at the end;
//!   see `cli::couple`).
//! * **Checkpoint.** `Model::checkpoint` asks every point in Gauss-point
//!   order; an owner on rank r > 0 sends its state to rank 0 (point to
//!   point, in order), so rank 0's `checkpoint.json` is complete and equal
//!   to that of a threaded run. A restart reads that file on every rank;
//!   each rank restores its own block. Restarts are tested with the same
//!   rank count; since the file is complete it is not tied to it.
//! * **Bit-identical.** An RVE evaluation depends only on its committed
//!   state and its increment, so the owner computes bitwise the answer the
//!   threaded run computes; f64 values travel as raw bytes. The tables,
//!   VTU files and checkpoints equal those of the threaded run; only the
//!   `rve_time_s` column (CPU seconds, summed over the ranks) differs.
//! * **Errors.** An RVE failure travels with the answers, so every rank
//!   cuts the step identically. An error that ends the run on every rank
//!   (a step that fails after its cuts, bad input) is reported by rank 0
//!   with the exit code of a threaded run; an error on some ranks only
//!   aborts the whole job (`MPI_Abort` with the exit code) after a grace
//!   period, since the other ranks may wait in a collective
//!   ([`Session::finish`]).
//!
//! The pass relies on the solver's call pattern: per Newton iteration one
//! prepass call per Gauss point, then at most one assembly call per Gauss
//! point with the same increment, then the next iteration, a commit or a
//! revert. A proxy asked for an answer that was not exchanged, or with
//! another increment than in the pass, fails loudly (the step is cut).
//! Meshes with degenerate elements at RVE Gauss points are refused (the
//! prepass skips such points, which would break the count).

use std::fmt;
use std::ops::Range;
use std::sync::atomic::Ordering;
use std::sync::{Arc, Mutex, MutexGuard};

use mpi::datatype::PartitionMut;
use mpi::environment::Universe;
use mpi::topology::SimpleCommunicator;
use mpi::traits::*;
use mpi::{Count, Threading};

use crate::error::FexdemError;
use crate::fem::assembly::{element_coords, point_gradients};
use crate::fem::material::{MaterialError, MaterialPoint, Tangent, Voigt};
use crate::fem::problem::{Problem, TangentSpec};
use crate::fem::quadrature::element_rule;
use crate::fem::solver::Model;
use crate::fem::FemError;
use crate::rve::Rve;

use super::factory::MaterialLibrary;
use super::run::build_model_with;
use super::rve_point::{RveClock, SnapshotSlot, OUTPUT_NAMES};

/// Environment variables set by MPI launchers (Open MPI's mpirun, MPICH's
/// hydra, Slurm's srun with PMI/PMIx): MPI is initialised only when one
/// of them is present, so the binary built with `mpi` still runs alone.
const LAUNCHER_VARIABLES: [&str; 4] = ["OMPI_COMM_WORLD_SIZE", "PMI_SIZE", "PMI_RANK", "PMIX_RANK"];

/// Ranks on this node, as the launchers report them.
const LOCAL_SIZE_VARIABLES: [&str; 2] = ["OMPI_COMM_WORLD_LOCAL_SIZE", "MPI_LOCALNRANKS"];

/// Message tags of the point-to-point transfers.
const TAG_CHECKPOINT: i32 = 17;
const TAG_SNAPSHOT: i32 = 18;

/// f64 per Gauss point in the answer exchange: ok flag, message length
/// (bytes), stress (6), tangent (36).
const ANSWER_LEN: usize = 2 + 6 + 36;
/// f64 per Gauss point in the committed exchange: stress (6), diagnostics.
const COMMITTED_LEN: usize = 6 + OUTPUT_NAMES.len();

type TrialAnswer = Result<(Voigt, Tangent), MaterialError>;

/// The world communicator, shareable between the rayon threads of a rank.
struct Comm(SimpleCommunicator);

// SAFETY: MPI is initialised with MPI_THREAD_SERIALIZED or higher
// ([`Session::start`] refuses less), and every MPI call goes through the
// mutex of [`MpiContext`], so no two threads call MPI at the same time.
unsafe impl Send for Comm {}

/// The ranks of a run: this process's rank and the communicator.
pub struct MpiContext {
    comm: Mutex<Comm>,
    rank: usize,
    size: usize,
}

impl fmt::Debug for MpiContext {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "MpiContext {{ rank: {}, size: {} }}",
            self.rank, self.size
        )
    }
}

fn count(n: usize) -> Count {
    Count::try_from(n).expect("MPI message longer than 2^31 elements")
}

/// Offsets of consecutive blocks of the given lengths.
fn displacements(counts: &[Count]) -> Vec<Count> {
    counts
        .iter()
        .scan(0, |acc, &c| {
            let d = *acc;
            *acc += c;
            Some(d)
        })
        .collect()
}

impl MpiContext {
    fn new(world: SimpleCommunicator) -> MpiContext {
        let (rank, size) = (world.rank() as usize, world.size() as usize);
        MpiContext {
            comm: Mutex::new(Comm(world)),
            rank,
            size,
        }
    }

    fn comm(&self) -> MutexGuard<'_, Comm> {
        self.comm.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// This process's rank (0 writes the output).
    pub fn rank(&self) -> usize {
        self.rank
    }

    /// Number of ranks.
    pub fn size(&self) -> usize {
        self.size
    }

    /// Rank r's block of `0..n`: `[r n / N, (r + 1) n / N)`.
    pub fn block(&self, r: usize, n: usize) -> Range<usize> {
        (r * n / self.size)..((r + 1) * n / self.size)
    }

    /// `MPI_Allgatherv`: every rank's `local` (rank r sends `counts[r]`
    /// values), concatenated in rank order, on every rank.
    fn all_gather_f64(&self, local: &[f64], counts: &[usize]) -> Vec<f64> {
        let counts: Vec<Count> = counts.iter().map(|&c| count(c)).collect();
        let displs = displacements(&counts);
        let total = counts.iter().map(|&c| c as usize).sum();
        let mut all = vec![0.0; total];
        if total == 0 {
            // empty buffers share one dangling address, which MPI refuses
            return all;
        }
        let comm = self.comm();
        let mut partition = PartitionMut::new(&mut all[..], &counts[..], &displs[..]);
        comm.0.all_gather_varcount_into(local, &mut partition);
        drop(comm);
        all
    }

    /// Every rank's byte string, in rank order, on every rank (lengths
    /// first, then `MPI_Allgatherv`).
    fn all_gather_bytes(&self, local: &[u8]) -> Vec<Vec<u8>> {
        let mut lengths = vec![0u64; self.size];
        let comm = self.comm();
        comm.0
            .all_gather_into(&(local.len() as u64), &mut lengths[..]);
        let counts: Vec<Count> = lengths.iter().map(|&l| count(l as usize)).collect();
        let displs = displacements(&counts);
        let mut all = vec![0u8; lengths.iter().sum::<u64>() as usize];
        if all.is_empty() {
            // empty buffers share one dangling address, which MPI refuses
            return vec![Vec::new(); self.size];
        }
        let mut partition = PartitionMut::new(&mut all[..], &counts[..], &displs[..]);
        comm.0.all_gather_varcount_into(local, &mut partition);
        drop(comm);
        counts
            .iter()
            .zip(&displs)
            .map(|(&c, &d)| all[d as usize..(d + c) as usize].to_vec())
            .collect()
    }

    fn send_bytes(&self, to: usize, tag: i32, bytes: &[u8]) {
        let comm = self.comm();
        comm.0.process_at_rank(to as i32).send_with_tag(bytes, tag);
    }

    fn receive_bytes(&self, from: usize, tag: i32) -> Vec<u8> {
        let comm = self.comm();
        let (bytes, _) = comm
            .0
            .process_at_rank(from as i32)
            .receive_vec_with_tag::<u8>(tag);
        bytes
    }

    /// Whether every rank reaches this point within `grace` (a
    /// non-blocking barrier, polled).
    fn all_stopped(&self, grace: std::time::Duration) -> bool {
        let comm = self.comm();
        let mut request = comm.0.immediate_barrier();
        let deadline = std::time::Instant::now() + grace;
        loop {
            match request.test() {
                Ok(_) => return true,
                Err(pending) => request = pending,
            }
            if std::time::Instant::now() > deadline {
                // an incomplete request must not be dropped; the job is
                // aborted next
                std::mem::forget(request);
                return false;
            }
            std::thread::sleep(std::time::Duration::from_millis(10));
        }
    }

    /// Stop every rank of the job with `code` (`MPI_Abort`).
    fn abort(&self, code: i32) -> ! {
        // no unlock needed: the process ends here
        let comm = self.comm();
        comm.0.abort(code)
    }
}

/// MPI for one `fexdem couple` process: initialised by [`Session::start`],
/// finalised when dropped.
pub struct Session {
    context: Arc<MpiContext>,
    // dropped last: MPI_Finalize
    _universe: Universe,
}

impl Session {
    /// Initialise MPI (thread level `Serialized`) if this process was
    /// started by an MPI launcher; `None` for a plain start.
    pub fn start() -> crate::error::Result<Option<Session>> {
        if !LAUNCHER_VARIABLES
            .iter()
            .any(|v| std::env::var_os(v).is_some())
        {
            return match std::env::var("SLURM_NTASKS").map(|n| n.parse::<usize>()) {
                // N copies of the whole run into one directory: refuse
                Ok(Ok(n)) if n > 1 && std::env::var_os("SLURM_PROCID").is_some() => {
                    Err(FexdemError::BadInput(format!(
                        "started by srun as one of {n} tasks without an MPI environment (no PMI/PMIx variables); use `srun --mpi=pmix` (or pmi2), or mpirun"
                    )))
                }
                _ => Ok(None),
            };
        }
        let (universe, level) = mpi::initialize_with_threading(Threading::Serialized)
            .ok_or_else(|| FexdemError::Other("MPI was already initialised".into()))?;
        if level < Threading::Serialized {
            return Err(FexdemError::Other(format!(
                "the MPI library provides thread level {level:?}; fexdem needs Serialized (rayon threads call MPI one at a time)"
            )));
        }
        let context = Arc::new(MpiContext::new(universe.world()));
        Ok(Some(Session {
            context,
            _universe: universe,
        }))
    }

    /// Rayon threads per rank when `--threads` is not given: the cores of
    /// this node divided by the ranks on it (`OMPI_COMM_WORLD_LOCAL_SIZE`
    /// of Open MPI, `MPI_LOCALNRANKS` of MPICH), at least 1; `None` when
    /// the launcher does not say.
    pub fn default_threads(&self) -> Option<usize> {
        let local: usize = LOCAL_SIZE_VARIABLES
            .iter()
            .find_map(|v| std::env::var(v).ok()?.parse().ok())?;
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        Some((cores / local.max(1)).max(1))
    }

    /// The ranks of this job.
    pub fn context(&self) -> Arc<MpiContext> {
        self.context.clone()
    }

    /// End the run. `Ok` finalises MPI normally. After an error, the ranks
    /// wait up to `ERROR_GRACE` (30 s) for each other (a non-blocking barrier):
    /// when all of them stopped (an error every rank saw, e.g. a step that
    /// failed after its cuts, or bad input), rank 0 returns the error (the
    /// caller prints it, exit code as in a threaded run, which the launcher
    /// returns) and the others exit quietly with 0 (a non-zero exit would
    /// make mpirun kill rank 0 before it reports); otherwise the error is
    /// printed with the
    /// rank and the whole job is aborted (`MPI_Abort` with the exit code),
    /// since the other ranks may wait in a collective forever.
    pub fn finish(self, result: crate::error::Result<()>) -> crate::error::Result<()> {
        let Err(e) = &result else {
            return result;
        };
        let (rank, code) = (self.context.rank, e.exit_code());
        if self.context.size == 1 || self.context.all_stopped(ERROR_GRACE) {
            if rank != 0 {
                drop(self); // MPI_Finalize
                std::process::exit(0);
            }
            return result;
        }
        eprintln!("fexdem couple (MPI rank {rank}): {e}");
        self.context.abort(code)
    }
}

/// How long a rank that stopped with an error waits for the others before
/// it aborts the job.
const ERROR_GRACE: std::time::Duration = std::time::Duration::from_secs(30);

/// Where the RVE Gauss points are and what the ranks know of them.
struct Pool {
    ctx: Arc<MpiContext>,
    /// Global Gauss-point number of each RVE Gauss point (slot).
    gauss_points: Vec<usize>,
    /// Slots of each rank.
    blocks: Vec<Range<usize>>,
    clock: RveClock,
    /// Snapshot Gauss points: slot and the published committed RVE.
    snapshots: Vec<(usize, SnapshotSlot)>,
    state: Mutex<PoolState>,
}

struct PoolState {
    /// The next `trial` calls are the Gauss-point pass (else: assembly).
    in_pass: bool,
    /// `trial` calls in the current pass / assembly.
    calls: usize,
    /// `commit` or `restore` calls since the last committed exchange.
    settled: usize,
    /// Answers of this rank's block in the current pass.
    own_answers: Vec<Option<TrialAnswer>>,
    /// Answers of all slots, from the last exchange.
    answers: Vec<Option<TrialAnswer>>,
    /// Committed stress and diagnostics of this rank's block.
    own_committed: Vec<[f64; COMMITTED_LEN]>,
    /// Committed stress and diagnostics of all slots.
    committed: Vec<[f64; COMMITTED_LEN]>,
}

fn encode_answer(answer: Option<&TrialAnswer>, values: &mut Vec<f64>, messages: &mut Vec<u8>) {
    let start = values.len();
    values.resize(start + ANSWER_LEN, 0.0);
    let v = &mut values[start..];
    match answer {
        Some(Ok((stress, tangent))) => {
            v[0] = 1.0;
            v[2..8].copy_from_slice(stress);
            for (i, row) in tangent.iter().enumerate() {
                v[8 + 6 * i..14 + 6 * i].copy_from_slice(row);
            }
        }
        Some(Err(e)) => {
            v[1] = e.0.len() as f64;
            messages.extend_from_slice(e.0.as_bytes());
        }
        None => {
            let m = b"not evaluated by its rank in the Gauss-point pass";
            v[1] = m.len() as f64;
            messages.extend_from_slice(m);
        }
    }
}

fn decode_answer(v: &[f64], messages: &[u8], at: &mut usize) -> TrialAnswer {
    if v[0] == 1.0 {
        let mut stress = [0.0; 6];
        stress.copy_from_slice(&v[2..8]);
        let mut tangent = [[0.0; 6]; 6];
        for (i, row) in tangent.iter_mut().enumerate() {
            row.copy_from_slice(&v[8 + 6 * i..14 + 6 * i]);
        }
        Ok((stress, tangent))
    } else {
        let len = v[1] as usize;
        let end = (*at + len).min(messages.len());
        let text = String::from_utf8_lossy(&messages[*at..end]).into_owned();
        *at = end;
        Err(MaterialError(text))
    }
}

impl Pool {
    fn n(&self) -> usize {
        self.gauss_points.len()
    }

    fn own(&self) -> Range<usize> {
        self.blocks[self.ctx.rank].clone()
    }

    fn owner(&self, slot: usize) -> usize {
        self.blocks.partition_point(|b| b.end <= slot)
    }

    fn state(&self) -> MutexGuard<'_, PoolState> {
        self.state.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// Book-keeping of one `trial` call of `slot` (`own`: the owner's
    /// answer); returns the answer the caller gets.
    fn after_trial(&self, slot: usize, own: Option<TrialAnswer>) -> TrialAnswer {
        let mut st = self.state();
        let answer = if st.in_pass {
            if let Some(a) = &own {
                let i = slot - self.own().start;
                st.own_answers[i] = Some(a.clone());
            }
            st.calls += 1;
            if st.calls == self.n() {
                self.exchange_answers(&mut st);
                st.in_pass = false;
                st.calls = 0;
            }
            own.unwrap_or_else(|| {
                if st.in_pass {
                    Err(MaterialError(format!(
                        "MPI: the answer of Gauss point {} (rank {}) is not exchanged yet",
                        self.gauss_points[slot],
                        self.owner(slot)
                    )))
                } else {
                    self.exchanged(&st, slot)
                }
            })
        } else {
            let a = own.unwrap_or_else(|| self.exchanged(&st, slot));
            st.calls += 1;
            if st.calls == self.n() {
                st.in_pass = true;
                st.calls = 0;
            }
            a
        };
        answer
    }

    fn exchanged(&self, st: &PoolState, slot: usize) -> TrialAnswer {
        st.answers[slot].clone().unwrap_or_else(|| {
            Err(MaterialError(format!(
                "MPI: no answer of Gauss point {} was exchanged",
                self.gauss_points[slot]
            )))
        })
    }

    /// All-gather the answers of the pass (and the RVE CPU time).
    fn exchange_answers(&self, st: &mut PoolState) {
        let mut values = Vec::with_capacity(ANSWER_LEN * st.own_answers.len() + 1);
        let mut messages = Vec::new();
        for a in &st.own_answers {
            encode_answer(a.as_ref(), &mut values, &mut messages);
        }
        values.push(self.clock.swap(0, Ordering::Relaxed) as f64);
        let counts: Vec<usize> = self
            .blocks
            .iter()
            .map(|b| ANSWER_LEN * b.len() + 1)
            .collect();
        let all = self.ctx.all_gather_f64(&values, &counts);
        let all_messages = self.ctx.all_gather_bytes(&messages);
        let mut offset = 0;
        let mut nanos = 0.0;
        for (r, block) in self.blocks.iter().enumerate() {
            let mut at = 0;
            for slot in block.clone() {
                let v = &all[offset..offset + ANSWER_LEN];
                st.answers[slot] = Some(decode_answer(v, &all_messages[r], &mut at));
                offset += ANSWER_LEN;
            }
            nanos += all[offset];
            offset += 1;
        }
        self.clock.fetch_add(nanos as u64, Ordering::Relaxed);
        st.own_answers.iter_mut().for_each(|a| *a = None);
    }

    /// A commit or revert: the next `trial` calls start a new pass.
    fn reset_pass(&self, st: &mut PoolState) {
        st.in_pass = true;
        st.calls = 0;
        st.own_answers.iter_mut().for_each(|a| *a = None);
    }

    /// Book-keeping of one `commit` or `restore` of `slot` (`own`: the
    /// owner's committed stress and diagnostics).
    fn after_settle(&self, slot: usize, own: Option<[f64; COMMITTED_LEN]>) {
        let mut st = self.state();
        self.reset_pass(&mut st);
        if let Some(c) = own {
            let i = slot - self.own().start;
            st.own_committed[i] = c;
        }
        st.settled += 1;
        if st.settled == self.n() {
            st.settled = 0;
            let values: Vec<f64> = st.own_committed.iter().flatten().copied().collect();
            let counts: Vec<usize> = self
                .blocks
                .iter()
                .map(|b| COMMITTED_LEN * b.len())
                .collect();
            let all = self.ctx.all_gather_f64(&values, &counts);
            for (c, v) in st.committed.iter_mut().zip(all.chunks_exact(COMMITTED_LEN)) {
                c.copy_from_slice(v);
            }
            drop(st);
            self.send_snapshots();
        }
    }

    /// The committed RVEs of the snapshot Gauss points owned by ranks > 0
    /// go to rank 0 (which writes the particle files).
    fn send_snapshots(&self) {
        let rank = self.ctx.rank;
        for (slot, published) in &self.snapshots {
            let owner = self.owner(*slot);
            if owner == 0 {
                continue;
            }
            if rank == owner {
                let bytes = published
                    .lock()
                    .ok()
                    .and_then(|s| s.as_ref().map(Rve::to_checkpoint))
                    .unwrap_or_default();
                self.ctx.send_bytes(0, TAG_SNAPSHOT, &bytes);
            } else if rank == 0 {
                let bytes = self.ctx.receive_bytes(owner, TAG_SNAPSHOT);
                let rve = match Rve::from_checkpoint(&bytes) {
                    Ok(rve) => Some(rve),
                    Err(e) => {
                        eprintln!(
                            "fexdem couple: MPI: snapshot RVE of Gauss point {} from rank {owner} unreadable ({e}); its particle file is skipped",
                            self.gauss_points[*slot]
                        );
                        None
                    }
                };
                if let Ok(mut s) = published.lock() {
                    *s = rve;
                }
            }
        }
    }
}

/// An RVE Gauss point in an MPI run: the owner's [`DemRvePoint`]
/// (`local`), or a proxy that answers with the owner's exchanged results.
///
/// [`DemRvePoint`]: super::rve_point::DemRvePoint
struct DistributedPoint {
    slot: usize,
    pool: Arc<Pool>,
    local: Option<Box<dyn MaterialPoint>>,
    /// Proxy: the increment of the current pass.
    increment: Option<Voigt>,
    symmetric: bool,
}

fn committed_values(point: &dyn MaterialPoint) -> [f64; COMMITTED_LEN] {
    let mut c = [f64::NAN; COMMITTED_LEN];
    c[..6].copy_from_slice(&point.stress());
    let mut outputs = Vec::with_capacity(OUTPUT_NAMES.len());
    point.outputs(&mut outputs);
    for (slot, (_, v)) in c[6..].iter_mut().zip(outputs) {
        *slot = v;
    }
    c
}

impl MaterialPoint for DistributedPoint {
    fn trial(&mut self, de: &Voigt) -> TrialAnswer {
        match self.local.as_mut() {
            Some(point) => {
                let answer = point.trial(de);
                self.pool.after_trial(self.slot, Some(answer))
            }
            None => {
                let in_pass = self.pool.state().in_pass;
                if in_pass {
                    self.increment = Some(*de);
                } else if self.increment.map(|d| d.map(f64::to_bits)) != Some(de.map(f64::to_bits))
                {
                    // still count the call, then fail loudly
                    let _ = self.pool.after_trial(self.slot, None);
                    return Err(MaterialError(format!(
                        "MPI: Gauss point {} was assembled with another strain increment than in the Gauss-point pass",
                        self.pool.gauss_points[self.slot]
                    )));
                }
                self.pool.after_trial(self.slot, None)
            }
        }
    }

    fn commit(&mut self) {
        self.increment = None;
        let own = self.local.as_mut().map(|p| {
            p.commit();
            committed_values(p.as_ref())
        });
        self.pool.after_settle(self.slot, own);
    }

    fn revert(&mut self) {
        self.increment = None;
        if let Some(p) = self.local.as_mut() {
            p.revert();
        }
        self.pool.reset_pass(&mut self.pool.state());
    }

    fn checkpoint(&self) -> serde_json::Value {
        let ctx = &self.pool.ctx;
        match &self.local {
            Some(p) => {
                let state = p.checkpoint();
                if ctx.rank != 0 {
                    let bytes = serde_json::to_vec(&state).unwrap_or_default();
                    ctx.send_bytes(0, TAG_CHECKPOINT, &bytes);
                }
                state
            }
            None if ctx.rank == 0 => {
                let owner = self.pool.owner(self.slot);
                let bytes = ctx.receive_bytes(owner, TAG_CHECKPOINT);
                serde_json::from_slice(&bytes).unwrap_or_else(|e| {
                    serde_json::json!({
                        "kind": "unreadable",
                        "error": format!("MPI: state of Gauss point {} from rank {owner}: {e}", self.pool.gauss_points[self.slot]),
                    })
                })
            }
            None => serde_json::Value::Null,
        }
    }

    fn restore(&mut self, state: &serde_json::Value) -> Result<(), MaterialError> {
        self.increment = None;
        let own = match self.local.as_mut() {
            Some(p) => {
                p.restore(state)?;
                Some(committed_values(p.as_ref()))
            }
            None if state["kind"] != "dem_rve" => {
                return Err(MaterialError(
                    "checkpoint: expected a DEM RVE state (kind = \"dem_rve\")".to_owned(),
                ));
            }
            None => None,
        };
        self.pool.after_settle(self.slot, own);
        Ok(())
    }

    fn stress(&self) -> Voigt {
        match &self.local {
            Some(p) => p.stress(),
            None => {
                let c = self.pool.state().committed[self.slot];
                [c[0], c[1], c[2], c[3], c[4], c[5]]
            }
        }
    }

    fn tangent_is_symmetric(&self) -> bool {
        match &self.local {
            Some(p) => p.tangent_is_symmetric(),
            None => self.symmetric,
        }
    }

    fn outputs(&self, out: &mut Vec<(&'static str, f64)>) {
        match &self.local {
            Some(p) => p.outputs(out),
            None => {
                let c = self.pool.state().committed[self.slot];
                out.extend(OUTPUT_NAMES.iter().copied().zip(c[6..].iter().copied()));
            }
        }
    }
}

/// The RVE Gauss points of `problem` (global numbers) and the material of
/// each; refuses degenerate elements at RVE Gauss points.
fn rve_gauss_points(
    problem: &Problem,
    library: &MaterialLibrary,
) -> Result<Vec<(usize, usize)>, FemError> {
    let mesh = problem.read_mesh()?;
    let owner = problem.element_materials(&mesh)?;
    let mut points = Vec::new();
    let mut gp = 0;
    for (e, el) in mesh.elements.iter().enumerate() {
        let rule = element_rule(el.kind, problem.integration);
        let m = owner[e];
        if library.base(m).is_some() {
            let nn = el.kind.node_count();
            let x = element_coords(&mesh, e);
            for (g, qp) in rule.iter().enumerate() {
                if point_gradients(el.kind, &x[..nn], qp.xi).is_none() {
                    return Err(FemError::BadInput(format!(
                        "{}: element {e} is degenerate or inverted (det J <= 0 at Gauss point {g}); an MPI run needs valid RVE elements",
                        problem.mesh.display()
                    )));
                }
                points.push((gp + g, m));
            }
        }
        gp += rule.len();
    }
    Ok(points)
}

/// Build the model of `problem` for this rank: classical Gauss points as
/// usual, RVE Gauss points as `DistributedPoint`s (this rank's block with
/// their RVE, the others as proxies).
pub fn build_model(
    ctx: &Arc<MpiContext>,
    problem: &Problem,
    library: &MaterialLibrary,
) -> Result<Model, FemError> {
    let points = rve_gauss_points(problem, library)?;
    let n = points.len();
    let blocks: Vec<Range<usize>> = (0..ctx.size).map(|r| ctx.block(r, n)).collect();
    // every point starts as a clone of its material's base RVE
    let mut initial = Vec::with_capacity(n);
    let mut templates: Vec<Option<[f64; COMMITTED_LEN]>> = vec![None; problem.material.len()];
    for &(_, m) in &points {
        if templates[m].is_none() {
            let p = library.material_point(&problem.material[m], m, usize::MAX)?;
            templates[m] = Some(committed_values(p.as_ref()));
        }
        initial.push(templates[m].unwrap_or([f64::NAN; COMMITTED_LEN]));
    }
    let snapshots: Vec<(usize, SnapshotSlot)> = library
        .snapshots
        .iter()
        .filter_map(|(g, s)| {
            let slot = points.binary_search_by_key(g, |&(gp, _)| gp).ok()?;
            Some((slot, s.clone()))
        })
        .collect();
    let own = blocks[ctx.rank].clone();
    let pool = Arc::new(Pool {
        ctx: ctx.clone(),
        gauss_points: points.iter().map(|&(gp, _)| gp).collect(),
        clock: library.clock.clone(),
        snapshots,
        state: Mutex::new(PoolState {
            in_pass: true,
            calls: 0,
            settled: 0,
            own_answers: vec![None; own.len()],
            answers: vec![None; n],
            own_committed: initial[own.clone()].to_vec(),
            committed: initial,
        }),
        blocks,
    });
    // rank 0 writes the snapshots of every point: start them as the owner does
    if ctx.rank == 0 {
        for (slot, published) in &pool.snapshots {
            if !own.contains(slot) {
                let m = points[*slot].1;
                if let (Some(base), Ok(mut s)) = (library.base(m), published.lock()) {
                    *s = Some(base.rve.clone());
                }
            }
        }
    }
    let mut next_slot = 0;
    build_model_with(problem, |m, gp| {
        let Some(base) = library.base(m) else {
            return library.material_point(&problem.material[m], m, gp);
        };
        let slot = next_slot;
        next_slot += 1;
        let local = if own.contains(&slot) {
            Some(library.material_point(&problem.material[m], m, gp)?)
        } else {
            None
        };
        Ok(Box::new(DistributedPoint {
            slot,
            pool: pool.clone(),
            local,
            increment: None,
            symmetric: base.settings.tangent != TangentSpec::FiniteDifference,
        }))
    })
}
