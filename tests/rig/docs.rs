//! Every command block of README.md and docs/ is run as written, or says why not.
//!
//! Each ```sh block is preceded by a marker line: `<!-- doc-test: run -->` (the block must exit
//! 0), `<!-- doc-test: run exit 0 1 -->` (any of those exit codes: a real-time run whose timing
//! checks a loaded machine may fail), or `<!-- doc-test: skip REASON -->`. A block without a
//! marker fails the test, so that no command enters the docs unreviewed. A `run` block runs in
//! a folder of its own holding copies of scenarios/, docs/ and examples/ (a block may write
//! there, as the docs' commands do) and links to target/ and tests/, with the test's binaries
//! first on PATH: `target/release/NAME` and `cargo run --release -p NAME --` are those
//! binaries (the test profile's), and `cargo build` lines are dropped (they are built).

use crate::common::{bin, root, scratch};
use std::path::{Path, PathBuf};
use std::process::Command;

/// One ```sh block and its marker.
struct Block {
    file: String,
    line: usize,
    marker: Option<String>,
    text: String,
}

fn blocks(file: &Path) -> Vec<Block> {
    let text = std::fs::read_to_string(file).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    let name = file.strip_prefix(root()).unwrap().display().to_string();
    let mut out = Vec::new();
    let mut k = 0;
    while k < lines.len() {
        if lines[k].trim_end() != "```sh" {
            k += 1;
            continue;
        }
        let marker = lines[..k]
            .iter()
            .rev()
            .find(|l| !l.trim().is_empty())
            .and_then(|l| l.trim().strip_prefix("<!-- doc-test:"))
            .and_then(|l| l.strip_suffix("-->"))
            .map(|m| m.trim().to_string());
        let end = (k + 1..lines.len()).find(|&e| lines[e].trim_end() == "```").unwrap();
        out.push(Block {
            file: name.clone(),
            line: k + 1,
            marker,
            text: lines[k + 1..end].join("\n"),
        });
        k = end + 1;
    }
    out
}

fn documented() -> Vec<Block> {
    let mut files = vec![root().join("README.md")];
    let mut docs: Vec<PathBuf> = std::fs::read_dir(root().join("docs"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "md"))
        .collect();
    docs.sort();
    files.extend(docs);
    files.iter().flat_map(|f| blocks(f)).collect()
}

/// The block as the test runs it (module doc).
fn as_run(text: &str) -> String {
    text.lines()
        .filter(|l| !l.trim_start().starts_with("cargo build"))
        .map(|l| {
            let mut l = l.replace("target/release/", "");
            while let Some(at) = l.find("cargo run --release -p ") {
                let rest = &l[at + "cargo run --release -p ".len()..];
                let name_end = rest.find(' ').unwrap_or(rest.len());
                let name = rest[..name_end].to_string();
                let after =
                    rest[name_end..].trim_start().strip_prefix("--").unwrap_or(&rest[name_end..]);
                l = format!("{}{name}{after}", &l[..at]);
            }
            l
        })
        .collect::<Vec<_>>()
        .join("\n")
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let dest = to.join(e.file_name());
        if e.file_type().unwrap().is_dir() {
            copy_dir(&e.path(), &dest);
        } else {
            std::fs::copy(e.path(), dest).unwrap();
        }
    }
}

/// Runs one `run` block in its own folder; the exit code it gave.
fn run_block(b: &Block, dir: &Path) -> (i32, String) {
    for d in ["scenarios", "docs", "examples"] {
        copy_dir(&root().join(d), &dir.join(d));
    }
    for d in ["target", "tests", "config"] {
        std::os::unix::fs::symlink(root().join(d), dir.join(d)).unwrap();
    }
    let bin_dir = bin("monitor").parent().unwrap().to_path_buf();
    let path = format!("{}:{}", bin_dir.display(), std::env::var("PATH").unwrap_or_default());
    let script = as_run(&b.text);
    let o = Command::new("timeout")
        .args(["900", "bash", "-eo", "pipefail", "-c", &script])
        .current_dir(dir)
        .env("PATH", path)
        .output()
        .expect("cannot start bash");
    let said = format!(
        "{script}\n--- stdout\n{}\n--- stderr\n{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    (o.status.code().unwrap_or(-1), said)
}

/// The newcomer's path: README.md and docs/guide.md (the campaign pages' commands among them).
fn on_the_path(b: &Block) -> bool {
    b.file == "README.md" || b.file == "docs/guide.md"
}

#[test]
fn every_documented_command_block_is_marked_and_the_runnable_ones_run() {
    let all = documented();
    let unmarked: Vec<String> = all
        .iter()
        .filter(|b| b.marker.is_none())
        .map(|b| format!("{}:{}", b.file, b.line))
        .collect();
    assert!(unmarked.is_empty(), "command blocks without a doc-test marker: {unmarked:?}");
    let (ran, regenerated) = run_marked(all.iter().filter(|b| on_the_path(b)), "docs_commands");
    // The guide's first steps at least: a marker flipped to skip by mistake shows here.
    assert!(ran >= 6, "only {ran} blocks ran");
    assert_eq!(regenerated, CAMPAIGN_PAGES.len(), "a block rewrote each campaign page");
}

/// The other pages' blocks, apart from the path's so that the two halves (each a minute or
/// more of runs and solves) run side by side.
#[test]
fn every_runnable_block_of_the_reference_pages_runs() {
    let all = documented();
    let (ran, _) = run_marked(all.iter().filter(|b| !on_the_path(b)), "docs_reference");
    assert!(ran >= 4, "only {ran} blocks ran");
}

/// Runs every `run` block of `blocks` as its marker says (a `skip` names its reason): how many
/// ran, and how many rewrote a campaign page that then matched the shipped one.
fn run_marked<'a>(blocks: impl Iterator<Item = &'a Block>, folder: &str) -> (usize, usize) {
    let d = scratch(folder);
    let (mut ran, mut regenerated) = (0, 0);
    for b in blocks {
        let marker = b.marker.as_deref().unwrap_or("");
        if let Some(reason) = marker.strip_prefix("skip") {
            assert!(!reason.trim().is_empty(), "{}:{}: a skip names its reason", b.file, b.line);
            continue;
        }
        let codes: Vec<i32> = match marker.strip_prefix("run") {
            Some(rest) => match rest.trim().strip_prefix("exit") {
                Some(codes) => codes.split_whitespace().map(|c| c.parse().unwrap()).collect(),
                None if rest.trim().is_empty() => vec![0],
                None => panic!("{}:{}: unknown marker '{marker}'", b.file, b.line),
            },
            None => panic!("{}:{}: unknown marker '{marker}'", b.file, b.line),
        };
        let dir = d.join(format!("{}_{}", b.file.replace('/', "_"), b.line));
        let (code, said) = run_block(b, &dir);
        assert!(
            codes.contains(&code),
            "{}:{} exited {code} (expected {codes:?}):\n{said}",
            b.file,
            b.line
        );
        for page in CAMPAIGN_PAGES.iter().filter(|p| b.text.contains(&format!("--doc {p}"))) {
            let (shipped, made) = (read(&root().join(page)), read(&dir.join(page)));
            assert_eq!(
                lockstep_part(&shipped),
                lockstep_part(&made),
                "{page} is not what its command writes"
            );
            regenerated += 1;
        }
        ran += 1;
    }
    (ran, regenerated)
}

/// The pages a campaign command writes (`--doc`), each held to what it writes today.
const CAMPAIGN_PAGES: [&str; 2] = ["docs/delay-independence.md", "docs/delay-dependent.md"];

fn read(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// What a campaign page says that the lockstep runs decide, the same on any machine: the page
/// with its wall time left out, and of the real-time section's rows only the lockstep columns
/// (the real-time verdicts, overruns and delays are this machine's, as the page says).
fn lockstep_part(page: &str) -> Vec<String> {
    let (before, after) =
        page.split_once("## Real time agrees with lockstep").unwrap_or((page, ""));
    let wall = |l: &str| match l.find(" lockstep runs of the three rig processes in ") {
        Some(at) => l[..at].to_string(),
        None => l.to_string(),
    };
    let mut out: Vec<String> = before.lines().map(wall).collect();
    for row in after.lines().filter(|l| l.starts_with("| ") && !l.starts_with("| controller")) {
        let cells: Vec<&str> = row.split('|').map(str::trim).collect();
        // controller, placement, tau, eps, lockstep verdict, lockstep ripple.
        let lockstep = [1, 2, 3, 4, 5, 7].map(|k| cells.get(k).copied().unwrap_or(""));
        out.push(lockstep.join(" | "));
    }
    out
}

#[test]
fn a_block_is_run_with_the_tests_binaries() {
    assert_eq!(
        as_run("cargo build --release -p monitor\ncargo run --release -p ctrl-proc -- check --cert c.json\ntarget/release/monitor run --scenario s.toml"),
        "ctrl-proc check --cert c.json\nmonitor run --scenario s.toml"
    );
}
