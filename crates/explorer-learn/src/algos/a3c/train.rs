//! A3C as the trainer drives it: the coordinator on the calling thread hands episodes to
//! the workers and passes the finished ones to the trainer; each worker plays and learns
//! (steps 1–6 of the module docs of [`super`]).

use super::{A3c, A3cConfig, Local};
use crate::LearnError;
use crate::adapters::env::Environment;
use crate::common::Agent;
use crate::common::actors::Actors;
use crate::training::trainer::{FamilyRun, Finished, Run, with_threads};
use explorer_nn::tensors::TensorMap;
use std::ops::Range;
use std::sync::mpsc;
use std::sync::{Condvar, Mutex};
use std::time::Duration;

/// Hands out training episodes to the workers, up to a limit the coordinator moves.
struct Scheduler {
    state: Mutex<Sched>,
    wake: Condvar,
}

#[derive(Debug)]
struct Sched {
    next: u64,
    limit: u64,
    closed: bool,
    /// The run's steps so far, counted by the workers as their episodes end, and its
    /// budget: no episode starts once the budget is spent, so with one worker the run
    /// stops at the same episode whatever the threads' timing.
    steps: u64,
    max_steps: Option<u64>,
}

impl Scheduler {
    fn lock(&self) -> std::sync::MutexGuard<'_, Sched> {
        self.state.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// The next episode to play, waiting while none may start; `None` once closed.
    fn take(&self) -> Option<u64> {
        let mut s = self.lock();
        loop {
            if s.closed {
                return None;
            }
            let spent = s.max_steps.is_some_and(|max| s.steps >= max);
            if s.next < s.limit && !spent {
                s.next += 1;
                return Some(s.next - 1);
            }
            s = self.wake.wait(s).unwrap_or_else(|e| e.into_inner());
        }
    }

    fn close(&self) {
        self.lock().closed = true;
        self.wake.notify_all();
    }

    /// Counts the steps of an episode that ended.
    fn add_steps(&self, steps: u64) {
        self.lock().steps += steps;
    }
}

/// A worker's message to the coordinator.
enum Msg {
    Finished(Finished<()>),
    Failed(LearnError),
}

/// What every worker shares.
struct Shared<'a> {
    a3c: &'a A3c,
    sched: &'a Scheduler,
    seed: u64,
}

/// One worker thread: steps 1–6 of the module docs on the episodes the scheduler hands out.
fn worker<E: Environment>(
    actors: &mut Actors<E>,
    sh: &Shared<'_>,
    tx: &mpsc::Sender<Msg>,
) -> Result<(), LearnError> {
    let mut local = Local::new(sh.a3c, sh.seed);
    while let Some(e) = sh.sched.take() {
        let finished = local.episode(actors, e)?;
        sh.sched.add_steps(finished.steps);
        if tx.send(Msg::Finished(finished)).is_err() {
            return Ok(());
        }
    }
    Ok(())
}

/// A3C as the [`trainer`](crate::training::trainer) drives it: the calling thread coordinates — it
/// hands out the episodes of a range and passes each finished one to the trainer — while
/// `W` workers, each in a one-thread tensor pool with the environment of its slot, learn.
///
/// Checkpoints fall between episodes: a range ends at a checkpoint, so the workers stop
/// taking episodes there, and the range is over once those in flight are written. When
/// time is up the coordinator stops handing out episodes and waits for those in flight.
pub struct A3cRun<E> {
    /// One slot per worker.
    workers: Vec<Actors<E>>,
    a3c: A3c,
}

impl<E: Environment + Send> A3cRun<E> {
    /// A fresh learner (networks from stream 0 of `seed`) with one environment per worker.
    pub fn new(
        make_env: &(dyn Fn(usize) -> Result<E, LearnError> + Sync),
        cfg: &A3cConfig,
        seed: u64,
    ) -> Result<Self, LearnError> {
        let envs = (0..cfg.resolved_workers())
            .map(make_env)
            .collect::<Result<Vec<E>, _>>()?;
        let (obs_dim, act_dim) = (envs[0].obs_dim(), envs[0].action_dim());
        let a3c = A3c::new(
            cfg.clone(),
            obs_dim,
            act_dim,
            crate::common::stream_rng(seed, crate::common::streams::LEARNER),
        )?;
        Ok(Self {
            workers: envs.into_iter().map(|env| Actors::new(vec![env])).collect(),
            a3c,
        })
    }
}

impl<E: Environment + Send> FamilyRun for A3cRun<E> {
    type Episode = ();

    fn play(&mut self, episodes: Range<u64>, run: &mut Run<'_, ()>) -> Result<(), LearnError> {
        let sched = Scheduler {
            state: Mutex::new(Sched {
                next: episodes.start,
                limit: episodes.end,
                closed: false,
                steps: run.total_steps(),
                max_steps: run.max_steps(),
            }),
            wake: Condvar::new(),
        };
        let shared = Shared {
            a3c: &self.a3c,
            sched: &sched,
            seed: run.seed(),
        };
        let (tx, rx) = mpsc::channel::<Msg>();
        std::thread::scope(|scope| {
            for actors in self.workers.iter_mut() {
                let (tx, sh) = (tx.clone(), &shared);
                scope.spawn(move || {
                    let r = with_threads(1, || worker(actors, sh, &tx)).and_then(|r| r);
                    if let Err(e) = r {
                        let _ = tx.send(Msg::Failed(e));
                    }
                });
            }
            drop(tx);
            // The scheduler is closed on every path out of `coordinate`: the workers wait in
            // `Scheduler::take` until it is, so an error returned early (a failed CSV
            // write) fails the run instead of hanging it.
            let result = coordinate(&sched, &rx, run);
            sched.close();
            result
        })
    }

    fn save(&self, t: &mut TensorMap) -> serde_json::Value {
        serde_json::json!({ "agent": self.a3c.save(t) })
    }

    fn restore(&mut self, t: &mut TensorMap, state: &serde_json::Value) -> Result<(), LearnError> {
        self.a3c.load(t, &state["agent"])
    }

    fn updates(&self) -> u64 {
        self.a3c.updates()
    }

    fn end_session(&mut self) {
        self.a3c.refresh_policy();
    }
}

/// The coordinator's loop over one range: receives the workers' episodes and passes them to
/// the trainer until every episode handed out is written; once time is up it hands out no
/// more.
fn coordinate(
    sched: &Scheduler,
    rx: &mpsc::Receiver<Msg>,
    run: &mut Run<'_, ()>,
) -> Result<(), LearnError> {
    let mut stopping = false;
    while run.next_row() < sched.lock().limit {
        if !stopping && run.time_up() {
            stopping = true;
            let mut s = sched.lock();
            s.limit = s.next;
            continue;
        }
        match rx.recv_timeout(Duration::from_millis(100)) {
            Ok(Msg::Finished(f)) => {
                run.finished(f)?;
            }
            Ok(Msg::Failed(e)) => return Err(e),
            Err(mpsc::RecvTimeoutError::Timeout) => {}
            Err(mpsc::RecvTimeoutError::Disconnected) => {
                return Err(LearnError::Worker(
                    "a3c: every worker stopped before the run ended".into(),
                ));
            }
        }
    }
    Ok(())
}
