//! `scoutflow train`: train one policy from its config with the Python trainer.
//!
//! The learners (sb3-contrib TRPO, SB3 PPO) are Python, so this subcommand checks that the chosen
//! interpreter has the `scoutflow` package and the training extras, then runs
//! `python -m scoutflow.train CONFIG ...` with its output streamed to the terminal, and exits with
//! its status. See docs/training.md.

use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode, Stdio};

use anyhow::{Context, bail};

/// Environment variable naming the Python interpreter when `--python` is not given.
pub const PYTHON_ENV: &str = "SCOUTFLOW_PYTHON";

/// Interpreter used when neither `--python` nor `SCOUTFLOW_PYTHON` is given.
pub const DEFAULT_PYTHON: &str = "python3";

/// The modules the trainer imports, by the name `import` knows them.
const REQUIRED_MODULES: &[&str] = &[
    "scoutflow.train",
    "torch",
    "stable_baselines3",
    "sb3_contrib",
    "gymnasium",
    "onnx",
    "onnxruntime",
];

/// The install command printed when a module is missing (run from the repository root).
const INSTALL_HINT: &str = "-m pip install './crates/py[train]'";

/// Train one policy from its config (policies/configs/NAME.toml) and write NAME.onnx, NAME.json
/// and the learning curve (training/NAME-*.png, .csv). Any method, by the config's `[train]
/// algorithm`:
///
/// - trpo, ppo, maskable_ppo (deep RL on the Rust environments): runs `python -m
///   scoutflow.train`; one progress line per iteration (steps, steps/s, mean episode return,
///   elapsed, time left).
/// - dart, dagger (imitation of an expert): collects each `[[collect]]` data set (`scoutflow
///   collect ...`), fits the net (`python -m scoutflow.imitate`), then for each of `[dagger]
///   rounds` lets the round before's policy fly while the expert labels every step, aggregates
///   and fine-tunes; after every fit `[check]` flies the policy on tuning rooms. Progress: round,
///   step, elapsed, time left; at the end the check by round (NAME-rounds.png) and the loss of
///   every epoch (NAME-loss.png).
///
/// The Python package is built from crates/py with its `train` extras (torch, stable-baselines3,
/// sb3-contrib, onnx, onnxruntime).
///
///   scoutflow train policies/configs/search-basic-general.toml
///   scoutflow train policies/configs/transit.toml --smoke
///   scoutflow train policies/configs/search-iris-world.toml --out-dir /tmp/w --data /tmp/w/data
#[derive(clap::Args, Debug)]
#[command(verbatim_doc_comment)]
pub struct TrainArgs {
    /// Training config (TOML), e.g. policies/configs/search-basic-general.toml.
    pub config: PathBuf,
    /// Total environment steps (default: the config's `total_steps`).
    #[arg(long)]
    pub steps: Option<u64>,
    /// Train a few thousand steps on short episodes into a temporary folder (for CI).
    #[arg(long)]
    pub smoke: bool,
    /// Folder for NAME.onnx and NAME.json (default: policies; with --smoke a temporary folder).
    #[arg(long)]
    pub out_dir: Option<PathBuf>,
    /// Seed (default: the config's `seed`).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Python interpreter with the scoutflow package and its training extras
    /// (default: $SCOUTFLOW_PYTHON, else python3).
    #[arg(long)]
    pub python: Option<PathBuf>,
    /// DART and DAgger configs: the folder for the data sets and every round's policy
    /// (default: target/train/NAME).
    #[arg(long, value_name = "DIR")]
    pub data: Option<PathBuf>,
    /// DART and DAgger configs: threads of each collection (the rows do not depend on it).
    #[arg(long, default_value_t = 2)]
    pub threads: usize,
    /// DART and DAgger configs: reuse the DART data sets in --data made by the same command
    /// (the DAgger rounds' data are always collected afresh).
    #[arg(long)]
    pub reuse_data: bool,
    /// DART and DAgger configs: go on from the rounds already in --data: every round whose
    /// inputs (the config's tables that shape it, the round before) are unchanged is reused, up
    /// to the first that is not (a chain stopped part way, or given more rounds).
    #[arg(long)]
    pub resume: bool,
}

/// Runs the subcommand: checks the interpreter, then trains with its output streamed.
pub fn run(args: &TrainArgs) -> anyhow::Result<ExitCode> {
    if !args.config.is_file() {
        bail!(
            "{}: no such config file (the shipped ones are in policies/configs/)",
            args.config.display()
        );
    }
    let python = python_path(args.python.as_deref(), std::env::var_os(PYTHON_ENV));
    if let Some(chain) = crate::train_chain::ChainConfig::read(&args.config)? {
        return run_chain(args, &chain, python);
    }
    check_python(&python, REQUIRED_MODULES)?;
    let status = trainer(&python)
        .args(python_args(args))
        .status()
        .with_context(|| format!("cannot run the Python interpreter `{}`", python.display()))?;
    Ok(match status.code() {
        Some(0) => ExitCode::SUCCESS,
        Some(code) => ExitCode::from(u8::try_from(code).unwrap_or(1)),
        None => {
            eprintln!("error: the trainer was killed by a signal");
            ExitCode::FAILURE
        }
    })
}

/// A Python trainer process: output unbuffered (progress lines as they come), one OpenMP thread
/// unless `OMP_NUM_THREADS` says otherwise (the configs set torch's threads), no stdin.
pub fn trainer(python: &Path) -> Command {
    let mut c = Command::new(python);
    c.env("PYTHONUNBUFFERED", "1")
        .env(
            "OMP_NUM_THREADS",
            std::env::var_os("OMP_NUM_THREADS").unwrap_or_else(|| "1".into()),
        )
        .stdin(Stdio::null());
    c
}

/// The modules the imitation trainer imports.
const IMITATION_MODULES: &[&str] = &["scoutflow.imitate", "torch", "onnx", "onnxruntime"];

/// An imitation chain (`[train] algorithm = "dart"` or `"dagger"`).
fn run_chain(
    args: &TrainArgs,
    chain: &crate::train_chain::ChainConfig,
    python: PathBuf,
) -> anyhow::Result<ExitCode> {
    if args.steps.is_some() || args.seed.is_some() {
        bail!(
            "{}: --steps and --seed are for the RL configs; an imitation chain's episodes and seeds are in its [[collect]] and [dagger] tables",
            args.config.display()
        );
    }
    if args.threads == 0 {
        bail!("--threads 0: at least one thread");
    }
    check_python(&python, IMITATION_MODULES)?;
    let smoke = args.smoke || chain.smoke;
    let out_dir = match &args.out_dir {
        Some(d) => d.clone(),
        None if smoke => std::env::temp_dir().join(format!(
            "scoutflow-smoke-{}-{}",
            chain.name,
            std::process::id()
        )),
        None => PathBuf::from("policies"),
    };
    let data_dir = args
        .data
        .clone()
        .unwrap_or_else(|| Path::new("target").join("train").join(&chain.name));
    let run = crate::train_chain::ChainRun {
        config: args.config.clone(),
        out_dir,
        data_dir,
        threads: args.threads,
        python,
        smoke: args.smoke,
        reuse_data: args.reuse_data,
        resume: args.resume,
        command: recorded_command(args),
    };
    crate::train_chain::run(chain, &run)?;
    Ok(ExitCode::SUCCESS)
}

/// The interpreter: `--python`, else `$SCOUTFLOW_PYTHON` (when not empty), else `python3`.
pub fn python_path(flag: Option<&Path>, env: Option<OsString>) -> PathBuf {
    match (flag, env) {
        (Some(p), _) => p.to_path_buf(),
        (None, Some(e)) if !e.is_empty() => PathBuf::from(e),
        _ => PathBuf::from(DEFAULT_PYTHON),
    }
}

/// Checks that `python` runs and can import every module the trainer needs; the error names
/// the missing ones and the install command.
fn check_python(python: &Path, required: &[&str]) -> anyhow::Result<()> {
    let probe = format!(
        "import importlib, importlib.util\n\
         missing = []\n\
         for m in {required:?}:\n\
         \x20   try:\n\
         \x20       ok = importlib.util.find_spec(m) is not None\n\
         \x20   except ImportError:\n\
         \x20       ok = False\n\
         \x20   if not ok:\n\
         \x20       missing.append(m)\n\
         print(' '.join(missing))\n"
    );
    let out = Command::new(python)
        .arg("-c")
        .arg(probe)
        .stdin(Stdio::null())
        .output()
        .with_context(|| {
            format!(
                "cannot run the Python interpreter `{}`: give one with --python or ${PYTHON_ENV}",
                python.display()
            )
        })?;
    if !out.status.success() {
        bail!(
            "the Python interpreter `{}` failed: {}",
            python.display(),
            String::from_utf8_lossy(&out.stderr).trim()
        );
    }
    let missing = String::from_utf8_lossy(&out.stdout).trim().to_string();
    if !missing.is_empty() {
        bail!("{}", missing_message(python, &missing));
    }
    Ok(())
}

/// The message for modules missing from `python` (space-separated names in `missing`).
fn missing_message(python: &Path, missing: &str) -> String {
    let names: Vec<&str> = missing
        .split_whitespace()
        .map(|m| {
            if m.starts_with("scoutflow.") {
                "scoutflow"
            } else {
                m
            }
        })
        .collect();
    format!(
        "the Python interpreter `{py}` lacks {list}: install the scoutflow package with its \
         training extras from the repository root: `{py} {INSTALL_HINT}` (torch is a 2.8 GB \
         download; a virtual environment is advised, see docs/training.md), or point --python \
         or ${PYTHON_ENV} at an interpreter that has them",
        py = python.display(),
        list = names.join(", "),
    )
}

/// The arguments after the interpreter: `-m scoutflow.train CONFIG [flags] --record-command ...`.
pub fn python_args(args: &TrainArgs) -> Vec<OsString> {
    let mut v: Vec<OsString> = vec!["-m".into(), "scoutflow.train".into()];
    v.push(args.config.clone().into_os_string());
    v.extend(flag_args(args).into_iter().map(OsString::from));
    if let Some(dir) = &args.out_dir {
        v.push("--out-dir".into());
        v.push(dir.clone().into_os_string());
    }
    v.push("--record-command".into());
    v.push(recorded_command(args).into());
    v
}

fn flag_args(args: &TrainArgs) -> Vec<String> {
    let mut v = Vec::new();
    if let Some(steps) = args.steps {
        v.extend(["--steps".to_string(), steps.to_string()]);
    }
    if let Some(seed) = args.seed {
        v.extend(["--seed".to_string(), seed.to_string()]);
    }
    if args.smoke {
        v.push("--smoke".to_string());
    }
    v
}

/// The command line the sidecar records: `scoutflow train CONFIG [--steps N] [--seed S] [--smoke]
/// [--out-dir D]` (the interpreter is left out: it does not change the result).
pub fn recorded_command(args: &TrainArgs) -> String {
    let mut words = vec![
        "scoutflow".to_string(),
        "train".to_string(),
        shell_quote(&args.config.display().to_string()),
    ];
    words.extend(flag_args(args));
    if let Some(dir) = &args.out_dir {
        words.push("--out-dir".to_string());
        words.push(shell_quote(&dir.display().to_string()));
    }
    words.join(" ")
}

fn shell_quote(s: &str) -> String {
    let plain = !s.is_empty()
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || "-_./=:+,@".contains(c));
    if plain {
        s.to_string()
    } else {
        format!("'{}'", s.replace('\'', "'\\''"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn args(config: &str) -> TrainArgs {
        TrainArgs {
            config: PathBuf::from(config),
            steps: None,
            smoke: false,
            out_dir: None,
            seed: None,
            python: None,
            data: None,
            threads: 2,
            reuse_data: false,
            resume: false,
        }
    }

    #[test]
    fn python_is_flag_then_env_then_default() {
        let flag = PathBuf::from("/opt/venv/bin/python");
        assert_eq!(python_path(Some(&flag), Some("/x".into())), flag);
        assert_eq!(
            python_path(None, Some("/x/python".into())),
            PathBuf::from("/x/python")
        );
        assert_eq!(python_path(None, Some("".into())), PathBuf::from("python3"));
        assert_eq!(python_path(None, None), PathBuf::from("python3"));
    }

    #[test]
    fn plain_config_gives_module_call_and_recorded_command() {
        let a = args("policies/configs/transit.toml");
        let got: Vec<String> = python_args(&a)
            .into_iter()
            .map(|s| s.to_string_lossy().into_owned())
            .collect();
        assert_eq!(
            got,
            [
                "-m",
                "scoutflow.train",
                "policies/configs/transit.toml",
                "--record-command",
                "scoutflow train policies/configs/transit.toml"
            ]
        );
    }

    #[test]
    fn flags_are_passed_and_recorded() {
        let mut a = args("my configs/x.toml");
        a.steps = Some(4000);
        a.seed = Some(7);
        a.smoke = true;
        a.out_dir = Some(PathBuf::from("out/smoke"));
        a.python = Some(PathBuf::from("/venv/bin/python"));
        assert_eq!(
            recorded_command(&a),
            "scoutflow train 'my configs/x.toml' --steps 4000 --seed 7 --smoke --out-dir out/smoke"
        );
        let got: Vec<String> = python_args(&a)
            .into_iter()
            .map(|s| s.to_string_lossy().into_owned())
            .collect();
        assert_eq!(
            &got[..9],
            [
                "-m",
                "scoutflow.train",
                "my configs/x.toml",
                "--steps",
                "4000",
                "--seed",
                "7",
                "--smoke",
                "--out-dir"
            ]
        );
        assert_eq!(got[9], "out/smoke");
    }

    #[test]
    fn quoting_escapes_single_quotes() {
        assert_eq!(shell_quote("it's"), "'it'\\''s'");
        assert_eq!(shell_quote(""), "''");
    }

    #[test]
    fn missing_message_names_modules_and_install_command() {
        let m = missing_message(Path::new("/venv/bin/python"), "scoutflow.train torch");
        assert!(m.contains("lacks scoutflow, torch"), "{m}");
        assert!(
            m.contains("`/venv/bin/python -m pip install './crates/py[train]'`"),
            "{m}"
        );
    }

    #[test]
    fn missing_interpreter_is_a_clear_error() {
        let err = check_python(
            Path::new("/nonexistent/python-for-scoutflow"),
            REQUIRED_MODULES,
        )
        .err()
        .map(|e| format!("{e:#}"))
        .unwrap_or_default();
        assert!(
            err.contains("cannot run the Python interpreter `/nonexistent/python-for-scoutflow`"),
            "{err}"
        );
    }

    #[test]
    fn missing_config_is_refused_before_python_runs() {
        let mut a = args("/nonexistent/config.toml");
        a.python = Some(PathBuf::from("/nonexistent/python"));
        let err = run(&a).err().map(|e| format!("{e:#}")).unwrap_or_default();
        assert!(
            err.contains("/nonexistent/config.toml: no such config file"),
            "{err}"
        );
    }
}
