//! `scoutflow train` for imitation configs (`[train] algorithm = "dart"` or `"dagger"`): the
//! whole chain from its config alone.
//!
//! 1. Every `[[collect]]` table is a DART data set: `scoutflow collect ARGS --out DATA/dart-I`
//!    (the expert flies with noise on its actions; every step labelled).
//! 2. Round 0 fits the net on them: `python -m scoutflow.imitate CONFIG --dataset ...`.
//! 3. `[dagger] rounds` more rounds, each: the policy of the round before flies
//!    (`scoutflow collect [dagger] args --learner PREV.onnx --beta B --seed S`), the expert labels
//!    every step, the data sets so far are aggregated, and the net is fine-tuned from the
//!    round before (`--init`).
//! 4. After every fit, `[check] args` flies the round's policy closed loop (`scoutflow eval
//!    ARGS --policy P --json`, on tuning seeds and rooms only): the learning curve.
//!
//! The last round's policy is the result: `OUT/NAME.onnx`, its sidecar (the command is this
//! `scoutflow train` line, the wall time is the whole chain's, every round's data set and check
//! figures are in `training.rounds`), `OUT/training/NAME-rounds.csv` and `.png` (closed-loop area
//! and collided share by round) and `NAME-loss.png` (validation loss over every epoch of every
//! round). One progress line per step on stderr: round, step, elapsed, time left.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Instant;

use anyhow::{Context, bail, ensure};
use scoutflow_imitation::dataset::{clock, prefixed};
use serde::Deserialize;

/// Flags of `scoutflow collect` that the chain sets itself.
const SET_BY_CHAIN: &[&str] = &["--out", "--threads", "--learner", "--quiet"];
/// Flags of `scoutflow eval` that the chain sets itself.
const SET_BY_CHECK: &[&str] = &["--policy", "--json", "--out", "--figures"];
/// Most episodes a collection flies under `--smoke`.
const SMOKE_EPISODES: usize = 8;

/// The parts of an imitation config that the chain reads (the rest is the Python trainer's).
#[derive(Debug, Clone, Deserialize)]
pub struct ChainConfig {
    /// Policy name: `NAME.onnx`.
    pub name: String,
    /// A CI smoke config.
    #[serde(default)]
    pub smoke: bool,
    /// `[train]`: the algorithm and round 0's fit.
    pub train: TrainTable,
    /// The DART data sets, in order.
    #[serde(default)]
    pub collect: Vec<CollectTable>,
    /// The DAgger rounds (`algorithm = "dagger"`).
    pub dagger: Option<DaggerTable>,
    /// The closed-loop check after every fit.
    pub check: Option<CheckTable>,
    /// The whole config as read (what a round's key is made of).
    #[serde(skip)]
    pub table: toml::Table,
}

/// `[train]` as the chain reads it.
#[derive(Debug, Clone, Deserialize)]
pub struct TrainTable {
    /// `dart` or `dagger` here (`trpo`, `ppo`, `maskable_ppo`: the RL trainer).
    pub algorithm: Option<String>,
}

/// One `[[collect]]` table.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CollectTable {
    /// The arguments of `scoutflow collect` (a kind and its flags; no `--out`, `--threads`).
    pub args: String,
}

/// `[dagger]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DaggerTable {
    /// DAgger rounds after round 0.
    pub rounds: usize,
    /// The arguments of each round's `scoutflow collect` (a kind that takes `--learner`).
    pub args: String,
    /// Round k's episodes are drawn from seed `first_seed + k - 1`.
    pub first_seed: u64,
    /// Round k's `--beta` (the share of steps the expert flies): `beta[k - 1]`, the last one
    /// for later rounds.
    pub beta: Vec<f64>,
    /// Epochs of each round's fine-tuning (round 0: `[train] epochs`).
    pub epochs: u32,
    /// Learning rate of each round's fine-tuning.
    pub learning_rate: f64,
}

/// `[check]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CheckTable {
    /// The arguments of `scoutflow eval` (`case1 ...` or `rooms ...`, tuning seeds).
    pub args: String,
}

impl ChainConfig {
    /// Reads `path` when its `[train] algorithm` is `dart` or `dagger`; `Ok(None)` for any other
    /// config (the RL trainer's).
    pub fn read(path: &Path) -> anyhow::Result<Option<Self>> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("{}: cannot read", path.display()))?;
        let value: toml::Table =
            toml::from_str(&text).with_context(|| format!("{}: not valid TOML", path.display()))?;
        let algorithm = value
            .get("train")
            .and_then(|t| t.get("algorithm"))
            .and_then(|a| a.as_str());
        if !matches!(algorithm, Some("dart" | "dagger")) {
            return Ok(None);
        }
        let mut cfg: Self = toml::from_str(&text).with_context(|| format!("{}", path.display()))?;
        cfg.table = value;
        cfg.check()
            .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
        Ok(Some(cfg))
    }

    /// Every table checked, each refusal naming the key.
    pub fn check(&self) -> anyhow::Result<()> {
        ensure!(
            self.collect.iter().all(|c| !c.args.trim().is_empty()),
            "[[collect]] args: empty"
        );
        ensure!(
            !self.collect.is_empty(),
            "no [[collect]] table: a DART or DAgger chain starts from at least one data set"
        );
        for (i, c) in self.collect.iter().enumerate() {
            refuse_flags(
                &format!("[[collect]] {} args", i + 1),
                &c.args,
                SET_BY_CHAIN,
            )?;
        }
        match (self.algorithm(), &self.dagger) {
            ("dart", Some(_)) => bail!("[dagger]: only with [train] algorithm = \"dagger\""),
            ("dagger", None) => bail!("[train] algorithm = \"dagger\" needs a [dagger] table"),
            ("dagger", Some(d)) => {
                ensure!(d.rounds >= 1, "[dagger] rounds: at least 1");
                ensure!(!d.beta.is_empty(), "[dagger] beta: at least one value");
                ensure!(
                    d.beta.iter().all(|b| (0.0..=1.0).contains(b)),
                    "[dagger] beta: each in [0, 1]"
                );
                ensure!(d.epochs >= 1, "[dagger] epochs: at least 1");
                ensure!(
                    d.learning_rate.is_finite() && d.learning_rate > 0.0,
                    "[dagger] learning_rate: a positive number"
                );
                let mut set = SET_BY_CHAIN.to_vec();
                set.extend(["--seed", "--beta", "--noise"]);
                refuse_flags("[dagger] args", &d.args, &set)?;
            }
            _ => {}
        }
        if let Some(c) = &self.check {
            refuse_flags("[check] args", &c.args, SET_BY_CHECK)?;
            let case = c.args.split_whitespace().next().unwrap_or("");
            ensure!(
                matches!(case, "case1" | "rooms" | "case2"),
                "[check] args: `{case}`: the check is `case1 ...` or `rooms ...` (a search policy's true area and collisions) or `case2 ...` (a transit policy's arrivals and collisions)"
            );
        }
        Ok(())
    }

    fn algorithm(&self) -> &str {
        self.train.algorithm.as_deref().unwrap_or("dart")
    }

    /// Round k's beta (k from 1).
    fn beta(&self, k: usize) -> f64 {
        self.dagger.as_ref().map_or(0.0, |d| {
            d.beta.get(k - 1).or(d.beta.last()).copied().unwrap_or(0.0)
        })
    }
}

fn refuse_flags(what: &str, args: &str, set: &[&str]) -> anyhow::Result<()> {
    ensure!(
        !args.contains(['"', '\'']),
        "{what}: no quotes (words are split at spaces)"
    );
    for w in args.split_whitespace() {
        let flag = w.split('=').next().unwrap_or(w);
        ensure!(
            !set.contains(&flag),
            "{what}: `{flag}` is set by scoutflow train itself (leave it out)"
        );
    }
    Ok(())
}

/// How to run a chain: what `scoutflow train` was given.
#[derive(Debug, Clone)]
pub struct ChainRun {
    /// The config file.
    pub config: PathBuf,
    /// Where the result goes.
    pub out_dir: PathBuf,
    /// Where the data sets and rounds go.
    pub data_dir: PathBuf,
    /// Collection threads.
    pub threads: usize,
    /// Python interpreter.
    pub python: PathBuf,
    /// Small run: at most [`SMOKE_EPISODES`] episodes a collection, one round, one epoch.
    pub smoke: bool,
    /// Reuse DART data sets already in `data_dir` made by the same command.
    pub reuse_data: bool,
    /// Reuse every round already in `data_dir` whose inputs (the config's tables that shape it,
    /// its data sets' commands, the round before's key) are the same, up to the first that is
    /// not: a chain stopped part way, or given more rounds, goes on from there.
    pub resume: bool,
    /// The command line recorded in the sidecar.
    pub command: String,
}

/// One round's outcome: its data set, fit and check.
#[derive(Debug, Clone, serde::Serialize, Deserialize)]
pub struct RoundRecord {
    /// 0 for the DART fit.
    pub round: usize,
    /// The data set that the round added.
    pub dataset: Vec<String>,
    /// Rows trained on, every data set so far.
    pub rows: u64,
    /// The fit's last validation MSE (null: no validation rows).
    pub val_mse: Option<f64>,
    /// The closed-loop check: mean true area (clean, noisy), percent.
    pub check_area_pct: Option<[f64; 2]>,
    /// The check's collided trials and trials.
    pub check_collided: Option<[u64; 2]>,
    /// Seconds the round took (collection, fit and check).
    pub wall_s: f64,
}

/// Runs the chain; returns the policy file written.
pub fn run(cfg: &ChainConfig, run: &ChainRun) -> anyhow::Result<PathBuf> {
    let started = Instant::now();
    let me = std::env::current_exe().context("cannot find the scoutflow executable")?;
    let rounds = if run.smoke {
        cfg.dagger.as_ref().map_or(0, |d| d.rounds.min(1))
    } else {
        cfg.dagger.as_ref().map_or(0, |d| d.rounds)
    };
    let total_rounds = rounds + 1;
    std::fs::create_dir_all(&run.data_dir)
        .with_context(|| format!("creating {}", run.data_dir.display()))?;
    let mut progress = Progress {
        name: cfg.name.clone(),
        started,
        total_rounds,
        round_times: Vec::new(),
    };
    // Round 0: the DART data sets and the first fit.
    let mut records: Vec<RoundRecord> = Vec::new();
    let mut datasets: Vec<PathBuf> = (0..cfg.collect.len())
        .map(|i| run.data_dir.join(format!("dart-{i}")))
        .collect();
    let round_dir = |k: usize| run.data_dir.join(format!("round-{k}"));
    let policy_of = |k: usize| round_dir(k).join(format!("{}.onnx", cfg.name));
    let mut key = round_key(cfg, 0, "", run.smoke);
    let mut resuming = run.resume;
    let round_started = Instant::now();
    let reused = resuming
        .then(|| reusable(&round_dir(0), &cfg.name, &key))
        .flatten();
    if let Some(r) = reused {
        progress.say(0, &format!("reusing {} (--resume)", round_dir(0).display()));
        progress.round_times.push(r.wall_s);
        records.push(r);
    } else {
        resuming = false;
        let n = cfg.collect.len();
        for (i, c) in cfg.collect.iter().enumerate() {
            let prefix = &datasets[i];
            let args = collect_args(&c.args, prefix, run, &[]);
            if run.reuse_data && same_collection(prefix, &args) {
                let what = format!("data set {} of {n}: reusing {}", i + 1, prefix.display());
                progress.say(0, &what);
            } else {
                let what = format!("data set {} of {n}: scoutflow collect {}", i + 1, c.args);
                progress.say(0, &what);
                run_collect(&me, &args)?;
            }
        }
        let (_, record) = fit_and_check(cfg, run, &me, 0, &datasets, None, &mut progress)?;
        let record = RoundRecord {
            dataset: datasets.iter().map(|p| p.display().to_string()).collect(),
            wall_s: round_started.elapsed().as_secs_f64(),
            ..record
        };
        seal(&round_dir(0), &key, &record)?;
        progress.round_times.push(record.wall_s);
        records.push(record);
    }
    for k in 1..=rounds {
        let Some(d) = &cfg.dagger else { break };
        let round_started = Instant::now();
        let prefix = run.data_dir.join(format!("dagger-{k}"));
        datasets.push(prefix.clone());
        key = round_key(cfg, k, &key, run.smoke);
        let reused = resuming
            .then(|| reusable(&round_dir(k), &cfg.name, &key))
            .flatten();
        if let Some(r) = reused {
            progress.say(k, &format!("reusing {} (--resume)", round_dir(k).display()));
            progress.round_times.push(r.wall_s);
            records.push(r);
            continue;
        }
        resuming = false;
        let seed = d.first_seed + k as u64 - 1;
        let beta = cfg.beta(k);
        let extra = [
            "--seed".to_string(),
            seed.to_string(),
            "--learner".to_string(),
            policy_of(k - 1).display().to_string(),
            "--beta".to_string(),
            beta.to_string(),
        ];
        let args = collect_args(&d.args, &prefix, run, &extra);
        progress.say(
            k,
            &format!(
                "collecting: the round-{} policy flies, beta {beta}, seed {seed}",
                k - 1
            ),
        );
        run_collect(&me, &args)?;
        let init = policy_of(k - 1);
        let (_, record) = fit_and_check(cfg, run, &me, k, &datasets, Some(&init), &mut progress)?;
        let record = RoundRecord {
            dataset: vec![prefix.display().to_string()],
            wall_s: round_started.elapsed().as_secs_f64(),
            ..record
        };
        seal(&round_dir(k), &key, &record)?;
        progress.round_times.push(record.wall_s);
        records.push(record);
    }
    let last = policy_of(records.len() - 1);
    // The result: the last round's policy, its sidecar with the whole chain's record.
    std::fs::create_dir_all(&run.out_dir)
        .with_context(|| format!("creating {}", run.out_dir.display()))?;
    let onnx = run.out_dir.join(format!("{}.onnx", cfg.name));
    std::fs::copy(&last, &onnx)
        .with_context(|| format!("copying {} to {}", last.display(), onnx.display()))?;
    let sidecar_from = last.with_extension("json");
    let sidecar = onnx.with_extension("json");
    let mut doc: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(&sidecar_from)
            .with_context(|| format!("reading {}", sidecar_from.display()))?,
    )
    .with_context(|| format!("{}: not JSON", sidecar_from.display()))?;
    // The chain's time: every round's (a resumed round counts what it took when it ran).
    let wall_s: f64 = records.iter().map(|r| r.wall_s).sum();
    if let Some(t) = doc.get_mut("training").and_then(|t| t.as_object_mut()) {
        t.insert("command".into(), run.command.clone().into());
        t.insert("config".into(), run.config.display().to_string().into());
        t.insert("algorithm".into(), cfg.algorithm().into());
        t.insert(
            "fit_wall_time_s".into(),
            t.get("wall_time_s").cloned().unwrap_or_default(),
        );
        t.insert(
            "wall_time_s".into(),
            (((wall_s * 10.0).round()) / 10.0).into(),
        );
        t.insert("rounds".into(), serde_json::to_value(&records)?);
    }
    std::fs::write(&sidecar, serde_json::to_string_pretty(&doc)? + "\n")
        .with_context(|| format!("writing {}", sidecar.display()))?;
    let training = run.out_dir.join("training");
    let written = write_curves(&cfg.name, &records, &run.data_dir, &training)?;
    eprintln!(
        "== train {}: {} round(s) in {}; wrote {} {} {}",
        cfg.name,
        total_rounds,
        clock(wall_s),
        onnx.display(),
        sidecar.display(),
        written
            .iter()
            .map(|p| p.display().to_string())
            .collect::<Vec<_>>()
            .join(" ")
    );
    Ok(onnx)
}

/// The key of round `k`: sha256 of everything that shapes it (the config's name, kind, seed,
/// room kinds, `[env]`, `[policy]` and `[train]`; round 0: the `[[collect]]` words; round k:
/// `[dagger]`'s words, round k's seed and beta, epochs and learning rate, and round k - 1's key)
/// and of `--smoke`. Two runs with one key fly and fit the same (the chain is deterministic).
fn round_key(cfg: &ChainConfig, k: usize, prev_key: &str, smoke: bool) -> String {
    let mut s = String::new();
    for t in [
        "name",
        "kind",
        "seed",
        "room_kinds",
        "env",
        "policy",
        "train",
    ] {
        let v = cfg.table.get(t).map(|v| v.to_string()).unwrap_or_default();
        s.push_str(&format!("{t} = {v}\n"));
    }
    if k == 0 {
        for c in &cfg.collect {
            s.push_str(&format!("collect {}\n", c.args));
        }
    } else if let Some(d) = &cfg.dagger {
        s.push_str(&format!(
            "dagger {} | seed {} | beta {} | epochs {} | lr {} | after {prev_key}\n",
            d.args,
            d.first_seed + k as u64 - 1,
            cfg.beta(k),
            d.epochs,
            d.learning_rate
        ));
    }
    s.push_str(&format!("smoke {smoke}\n"));
    scoutflow_policy::sha256_hex(s.as_bytes())
}

/// Round `k`'s record when `--resume` may reuse it: its key file says `key` and its policy and
/// record are there.
fn reusable(dir: &Path, name: &str, key: &str) -> Option<RoundRecord> {
    let saved = std::fs::read_to_string(dir.join("key.txt")).ok()?;
    if saved.trim() != key || !dir.join(format!("{name}.onnx")).is_file() {
        return None;
    }
    serde_json::from_str(&std::fs::read_to_string(dir.join("record.json")).ok()?).ok()
}

/// Marks round `dir` done: its record and key (written last).
fn seal(dir: &Path, key: &str, record: &RoundRecord) -> anyhow::Result<()> {
    std::fs::write(
        dir.join("record.json"),
        serde_json::to_string_pretty(record)?,
    )
    .with_context(|| format!("writing {}", dir.join("record.json").display()))?;
    std::fs::write(dir.join("key.txt"), key)
        .with_context(|| format!("writing {}", dir.join("key.txt").display()))
}

struct Progress {
    name: String,
    started: Instant,
    total_rounds: usize,
    round_times: Vec<f64>,
}

impl Progress {
    fn say(&self, round: usize, what: &str) {
        let elapsed = self.started.elapsed().as_secs_f64();
        let left = if self.round_times.is_empty() {
            "time left: after round 0".to_string()
        } else {
            let mean = self.round_times.iter().sum::<f64>() / self.round_times.len() as f64;
            let done = self.round_times.len();
            let left_s = mean * self.total_rounds.saturating_sub(done) as f64;
            format!("about {} left", clock(left_s))
        };
        eprintln!(
            "== train {}: round {round}/{} | {what} | elapsed {}, {left}",
            self.name,
            self.total_rounds - 1,
            clock(elapsed)
        );
    }
}

/// The words of a collection: the config's, `--out PREFIX --threads N`, then `extra`; under
/// `--smoke`, `--episodes` at most [`SMOKE_EPISODES`].
fn collect_args(args: &str, prefix: &Path, run: &ChainRun, extra: &[String]) -> Vec<String> {
    let mut words: Vec<String> = args.split_whitespace().map(str::to_string).collect();
    if run.smoke {
        let mut found = false;
        for i in 0..words.len() {
            if words[i] == "--episodes" && i + 1 < words.len() {
                let n: usize = words[i + 1].parse().unwrap_or(SMOKE_EPISODES);
                words[i + 1] = n.min(SMOKE_EPISODES).to_string();
                found = true;
            }
        }
        if !found {
            words.extend(["--episodes".to_string(), SMOKE_EPISODES.to_string()]);
        }
    }
    words.extend([
        "--out".to_string(),
        prefix.display().to_string(),
        "--threads".to_string(),
        run.threads.to_string(),
    ]);
    words.extend(extra.iter().cloned());
    words
}

/// Whether `PREFIX.json` is a data set made by `scoutflow collect ARGS` (its recorded command).
fn same_collection(prefix: &Path, args: &[String]) -> bool {
    let Ok(text) = std::fs::read_to_string(prefixed(prefix, "json")) else {
        return false;
    };
    let Ok(doc) = serde_json::from_str::<serde_json::Value>(&text) else {
        return false;
    };
    let want = format!("scoutflow collect {}", args.join(" "));
    prefixed(prefix, "bin").is_file() && doc.get("command").and_then(|c| c.as_str()) == Some(&want)
}

fn run_collect(me: &Path, args: &[String]) -> anyhow::Result<()> {
    let status = Command::new(me)
        .arg("collect")
        .args(args)
        .stdin(Stdio::null())
        .status()
        .context("cannot run scoutflow collect")?;
    ensure!(
        status.success(),
        "scoutflow collect {} failed ({status})",
        args.join(" ")
    );
    Ok(())
}

/// Fits round `k` on `datasets` (from `init`), then checks it; returns its policy file and
/// record (without the data set and the round's wall time).
fn fit_and_check(
    cfg: &ChainConfig,
    run: &ChainRun,
    me: &Path,
    k: usize,
    datasets: &[PathBuf],
    init: Option<&Path>,
    progress: &mut Progress,
) -> anyhow::Result<(PathBuf, RoundRecord)> {
    let dir = run.data_dir.join(format!("round-{k}"));
    let summary = dir.join("summary.json");
    let mut py = crate::train::trainer(&run.python);
    py.args(["-m", "scoutflow.imitate"]).arg(&run.config);
    for d in datasets {
        py.arg("--dataset").arg(d);
    }
    py.arg("--out-dir").arg(&dir).arg("--summary").arg(&summary);
    py.args(["--algorithm", cfg.algorithm(), "--command", &run.command]);
    if let (Some(d), true) = (&cfg.dagger, k > 0) {
        py.args(["--epochs", &d.epochs.to_string()]);
        py.args(["--learning-rate", &d.learning_rate.to_string()]);
    }
    if run.smoke {
        py.args(["--epochs", "1"]);
    }
    if let Some(p) = init {
        py.arg("--init").arg(p);
    }
    progress.say(k, &format!("fitting on {} data set(s)", datasets.len()));
    let status = py
        .status()
        .with_context(|| format!("cannot run `{}`", run.python.display()))?;
    ensure!(
        status.success(),
        "round {k}: python -m scoutflow.imitate failed ({status})"
    );
    let s: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(&summary)
            .with_context(|| format!("reading {}", summary.display()))?,
    )
    .with_context(|| format!("{}: not JSON", summary.display()))?;
    let onnx = dir.join(format!("{}.onnx", cfg.name));
    let mut record = RoundRecord {
        round: k,
        dataset: Vec::new(),
        rows: s.get("rows").and_then(|v| v.as_u64()).unwrap_or(0),
        val_mse: s.get("final_val_mse").and_then(|v| v.as_f64()),
        check_area_pct: None,
        check_collided: None,
        wall_s: 0.0,
    };
    if let (Some(c), false) = (&cfg.check, run.smoke) {
        progress.say(
            k,
            &format!("checking: scoutflow eval {} --policy ...", c.args),
        );
        let (area, collided) = check(me, &c.args, &onnx)?;
        eprintln!(
            "   round {k}: {:.1} % clean, {:.1} % noisy (true area; case 2: arrived); {} of {} trials collided",
            area[0], area[1], collided[0], collided[1]
        );
        record.check_area_pct = Some(area);
        record.check_collided = Some(collided);
    }
    Ok((onnx, record))
}

/// Runs `scoutflow eval ARGS --policy POLICY --json`; the mean true area of its clean and noisy
/// rows and the collided trials of all of them.
fn check(me: &Path, args: &str, policy: &Path) -> anyhow::Result<([f64; 2], [u64; 2])> {
    let out = Command::new(me)
        .arg("eval")
        .args(args.split_whitespace())
        .arg("--policy")
        .arg(policy)
        .arg("--json")
        .stdin(Stdio::null())
        .stderr(Stdio::inherit())
        .output()
        .context("cannot run scoutflow eval")?;
    ensure!(
        out.status.success(),
        "scoutflow eval {args} --policy {} failed ({})",
        policy.display(),
        out.status
    );
    let doc: serde_json::Value =
        serde_json::from_slice(&out.stdout).context("scoutflow eval --json: not JSON")?;
    check_figures(&doc)
}

/// The clean and noisy mean true area (trial-weighted; case 2: the share of trials that
/// arrived) and the collided trials of an `eval case1`, `eval rooms` or `eval case2` JSON report.
pub fn check_figures(doc: &serde_json::Value) -> anyhow::Result<([f64; 2], [u64; 2])> {
    let rows = doc
        .get("rows")
        .and_then(|r| r.as_array())
        .context("the eval report has no rows")?;
    let mut sum = [0.0f64; 2];
    let mut n = [0u64; 2];
    let mut collided = 0u64;
    for r in rows {
        let trials = r.get("trials").and_then(|v| v.as_u64()).unwrap_or(0);
        let area = r
            .get("mean_area_pct")
            .and_then(|v| v.as_f64())
            .or_else(|| {
                r.get("area")
                    .and_then(|a| a.get("mean"))
                    .and_then(|v| v.as_f64())
            })
            .or_else(|| {
                let reached = r.get("reached").and_then(|v| v.as_u64())?;
                Some(100.0 * reached as f64 / trials.max(1) as f64)
            })
            .context("an eval row without its mean area or arrivals")?;
        let hit = r
            .get("collisions")
            .and_then(|v| v.as_u64())
            .or_else(|| {
                r.get("collided")
                    .and_then(|c| c.get("k"))
                    .and_then(|v| v.as_u64())
            })
            .context("an eval row without its collisions")?;
        let p = usize::from(r.get("pose").and_then(|v| v.as_str()) == Some("noisy"));
        sum[p] += area * trials as f64;
        n[p] += trials;
        collided += hit;
    }
    ensure!(n[0] + n[1] > 0, "the eval report flew no trials");
    let mean = |i: usize| {
        if n[i] > 0 {
            sum[i] / n[i] as f64
        } else {
            f64::NAN
        }
    };
    Ok(([mean(0), mean(1)], [collided, n[0] + n[1]]))
}

/// `NAME-rounds.csv` / `.png` (the check by round) and `NAME-loss.png` (the validation loss of
/// every epoch of every round) into `dir`.
fn write_curves(
    name: &str,
    records: &[RoundRecord],
    data_dir: &Path,
    dir: &Path,
) -> anyhow::Result<Vec<PathBuf>> {
    use scoutflow_render::{Chart, Series, render_chart};
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let mut written = Vec::new();
    let mut csv = String::from(
        "round,rows,val_mse,check_area_clean_pct,check_area_noisy_pct,check_collided,check_trials,wall_s\n",
    );
    let opt = |x: Option<f64>| x.map_or(String::new(), |v| format!("{v}"));
    for r in records {
        csv.push_str(&format!(
            "{},{},{},{},{},{},{},{:.1}\n",
            r.round,
            r.rows,
            opt(r.val_mse),
            opt(r.check_area_pct.map(|a| a[0])),
            opt(r.check_area_pct.map(|a| a[1])),
            r.check_collided.map_or(String::new(), |c| c[0].to_string()),
            r.check_collided.map_or(String::new(), |c| c[1].to_string()),
            r.wall_s
        ));
    }
    let path = dir.join(format!("{name}-rounds.csv"));
    std::fs::write(&path, csv).with_context(|| format!("writing {}", path.display()))?;
    written.push(path);
    let checked: Vec<&RoundRecord> = records
        .iter()
        .filter(|r| r.check_area_pct.is_some())
        .collect();
    if !checked.is_empty() {
        let series = |label: &str, f: &dyn Fn(&RoundRecord) -> f64| Series {
            label: label.to_string(),
            points: checked.iter().map(|r| [r.round as f64, f(r)]).collect(),
            dashed: false,
        };
        let chart = Chart {
            title: format!("{name}: closed-loop check after each round"),
            x_label: "round (0: DART)".into(),
            y_label: "percent".into(),
            series: vec![
                series("clean: true area (transit: arrived)", &|r| {
                    r.check_area_pct.map_or(f64::NAN, |a| a[0])
                }),
                series("noisy: true area (transit: arrived)", &|r| {
                    r.check_area_pct.map_or(f64::NAN, |a| a[1])
                }),
                series("trials collided", &|r| {
                    r.check_collided
                        .map_or(f64::NAN, |c| 100.0 * c[0] as f64 / c[1].max(1) as f64)
                }),
            ],
            size_px: (800, 480),
        };
        let path = dir.join(format!("{name}-rounds.png"));
        std::fs::write(&path, render_chart(&chart)?)
            .with_context(|| format!("writing {}", path.display()))?;
        written.push(path);
    }
    // The loss over every epoch of every round, from the rounds' summaries.
    let mut train = Vec::new();
    let mut val = Vec::new();
    let mut epoch = 0.0;
    for r in records {
        let summary = data_dir
            .join(format!("round-{}", r.round))
            .join("summary.json");
        let Ok(text) = std::fs::read_to_string(&summary) else {
            continue;
        };
        let Ok(doc) = serde_json::from_str::<serde_json::Value>(&text) else {
            continue;
        };
        for row in doc
            .get("loss")
            .and_then(|l| l.as_array())
            .into_iter()
            .flatten()
        {
            epoch += 1.0;
            if let Some(t) = row.get("train_mse").and_then(|v| v.as_f64()) {
                train.push([epoch, t]);
            }
            if let Some(v) = row.get("val_mse").and_then(|v| v.as_f64()) {
                val.push([epoch, v]);
            }
        }
    }
    if !train.is_empty() {
        let chart = Chart {
            title: format!("{name}: loss over every epoch of every round"),
            x_label: "epoch (all rounds in turn)".into(),
            y_label: "MSE".into(),
            series: vec![
                Series {
                    label: "training".into(),
                    points: train,
                    dashed: false,
                },
                Series {
                    label: "validation".into(),
                    points: val,
                    dashed: true,
                },
            ],
            size_px: (800, 480),
        };
        let path = dir.join(format!("{name}-loss.png"));
        std::fs::write(&path, render_chart(&chart)?)
            .with_context(|| format!("writing {}", path.display()))?;
        written.push(path);
    }
    Ok(written)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg(text: &str) -> anyhow::Result<ChainConfig> {
        let mut c: ChainConfig = toml::from_str(text)?;
        c.table = toml::from_str(text)?;
        c.check()?;
        Ok(c)
    }

    #[test]
    fn a_round_key_follows_what_shapes_the_round_and_not_the_round_count() {
        let keys = |text: &str| {
            let c = cfg(text).unwrap();
            let k0 = round_key(&c, 0, "", false);
            let k1 = round_key(&c, 1, &k0, false);
            let k2 = round_key(&c, 2, &k1, false);
            [k0, k1, k2]
        };
        let base = keys(CHAIN);
        // More rounds, or another check: the rounds so far are the same rounds.
        assert_eq!(keys(&CHAIN.replace("rounds = 3", "rounds = 9")), base);
        assert_eq!(keys(&CHAIN.replace("--trials 10", "--trials 20")), base);
        // Another DART data set changes every round; another beta for round 2 only round 2.
        let other = keys(&CHAIN.replace("--seed 1", "--seed 2"));
        assert!(other.iter().zip(&base).all(|(a, b)| a != b));
        let beta = keys(&CHAIN.replace("beta = [0.5, 0.3]", "beta = [0.5, 0.2]"));
        assert_eq!(beta[..2], base[..2]);
        assert_ne!(beta[2], base[2]);
        let train = keys(&CHAIN.replace("[train]\n", "[train]\nepochs = 3\n"));
        assert!(train.iter().zip(&base).all(|(a, b)| a != b));
        let c = cfg(CHAIN).unwrap();
        assert_ne!(
            round_key(&c, 0, "", true),
            base[0],
            "--smoke is another chain"
        );
    }

    const CHAIN: &str = r#"
name = "x"
[train]
algorithm = "dagger"
[[collect]]
args = "cover --episodes 10 --seed 1"
[dagger]
rounds = 3
args = "cover --episodes 10"
first_seed = 101
beta = [0.5, 0.3]
epochs = 4
learning_rate = 0.001
[check]
args = "rooms --map-seed 500000 --trials 10"
"#;

    #[test]
    fn a_chain_config_reads_and_its_betas_repeat_the_last() {
        let c = cfg(CHAIN).unwrap();
        assert_eq!(c.dagger.as_ref().unwrap().rounds, 3);
        assert_eq!([c.beta(1), c.beta(2), c.beta(3)], [0.5, 0.3, 0.3]);
    }

    #[test]
    fn flags_the_chain_sets_are_refused_by_name() {
        let e = cfg(&CHAIN.replace("--episodes 10 --seed 1", "--episodes 10 --out /x"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("`--out` is set by scoutflow train"), "{e}");
        let e = cfg(&CHAIN.replace(
            "args = \"cover --episodes 10\"",
            "args = \"cover --seed 5\"",
        ))
        .unwrap_err()
        .to_string();
        assert!(e.contains("[dagger] args: `--seed`"), "{e}");
        let e = cfg(&CHAIN.replace("rooms --map-seed", "swarm --map-seed"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("`swarm`"), "{e}");
        let e = cfg(&CHAIN.replace("beta = [0.5, 0.3]", "beta = [1.5]"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("[dagger] beta"), "{e}");
        let e = cfg(&CHAIN.replace("algorithm = \"dagger\"", "algorithm = \"dart\""))
            .unwrap_err()
            .to_string();
        assert!(e.contains("[dagger]: only with"), "{e}");
        assert!(cfg(&CHAIN.replace("epochs = 4", "epochs = 4\nepoch = 5")).is_err());
    }

    #[test]
    fn smoke_caps_episodes_and_the_chain_adds_its_flags() {
        let run = ChainRun {
            config: "c.toml".into(),
            out_dir: "o".into(),
            data_dir: "d".into(),
            threads: 2,
            python: "python3".into(),
            smoke: true,
            reuse_data: false,
            resume: false,
            command: "scoutflow train c.toml".into(),
        };
        let w = collect_args(
            "cover --episodes 600 --seed 1",
            Path::new("d/dart-0"),
            &run,
            &[],
        );
        assert_eq!(
            w,
            [
                "cover",
                "--episodes",
                "8",
                "--seed",
                "1",
                "--out",
                "d/dart-0",
                "--threads",
                "2"
            ]
        );
        let w = collect_args(
            "search",
            Path::new("p"),
            &run,
            &["--beta".into(), "0.1".into()],
        );
        assert_eq!(
            w,
            [
                "search",
                "--episodes",
                "8",
                "--out",
                "p",
                "--threads",
                "2",
                "--beta",
                "0.1"
            ]
        );
    }

    #[test]
    fn check_figures_read_case1_and_rooms_reports() {
        let case1 = serde_json::json!({"rows": [
            {"pose": "clean", "trials": 20, "mean_area_pct": 90.0, "collisions": 1},
            {"pose": "noisy", "trials": 20, "mean_area_pct": 80.0, "collisions": 2},
            {"pose": "clean", "trials": 20, "mean_area_pct": 100.0, "collisions": 0},
        ]});
        let (area, hit) = check_figures(&case1).unwrap();
        assert_eq!(area, [95.0, 80.0]);
        assert_eq!(hit, [3, 60]);
        let rooms = serde_json::json!({"rows": [
            {"pose": "clean", "trials": 10, "area": {"mean": 70.0}, "collided": {"k": 4}},
            {"pose": "noisy", "trials": 10, "area": {"mean": 60.0}, "collided": {"k": 5}},
        ]});
        assert_eq!(check_figures(&rooms).unwrap(), ([70.0, 60.0], [9, 20]));
        let case2 = serde_json::json!({"rows": [
            {"pose": "clean", "trials": 20, "reached": 19, "collisions": 1},
            {"pose": "noisy", "trials": 20, "reached": 20, "collisions": 0},
        ]});
        assert_eq!(check_figures(&case2).unwrap(), ([95.0, 100.0], [1, 40]));
        assert!(check_figures(&serde_json::json!({"rows": []})).is_err());
    }
}
