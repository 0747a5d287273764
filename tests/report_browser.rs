//! The report pages in a real browser: `replay --report`'s index.html and the live
//! report of the demo trace, rendered by headless Chromium (installed by `.ci/run`),
//! screenshotted into `$CARGO_TARGET_TMPDIR/report_screens/` for people to look at.
//! Skipped, saying so, where no Chromium can run. The page structure (diagnosis first,
//! probes by spiral radius) is checked on the HTML whether or not a browser is there.

use std::path::{Path, PathBuf};
use std::process::Command;

use spiralwatch::io::trace::TraceReader;
use spiralwatch::monitor::event::Event;
use spiralwatch::replay::{load_setup, replay};
use spiralwatch::report::{ReportData, live_page};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// A Chromium that starts, or None.
fn chromium() -> Option<PathBuf> {
    for name in ["chromium", "chromium-browser", "google-chrome", "chrome"] {
        let ok = Command::new(name)
            .arg("--version")
            .output()
            .is_ok_and(|o| o.status.success());
        if ok {
            return Some(PathBuf::from(name));
        }
    }
    None
}

/// Screenshot `page` (a file) into `png` at the given window size; Err says why not.
fn screenshot(browser: &Path, page: &Path, png: &Path, size: &str) -> Result<(), String> {
    let _ = std::fs::remove_file(png);
    let profile = tempfile::tempdir().map_err(|e| e.to_string())?;
    let out = Command::new(browser)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-dev-shm-usage",
            "--hide-scrollbars",
            "--no-first-run",
            "--allow-file-access-from-files",
        ])
        .arg(format!("--user-data-dir={}", profile.path().display()))
        .arg(format!("--window-size={size}"))
        .arg(format!("--screenshot={}", png.display()))
        .arg(format!("file://{}", page.display()))
        .output()
        .map_err(|e| e.to_string())?;
    if !png.exists() {
        return Err(format!(
            "no screenshot written (status {:?}): {}",
            out.status.code(),
            String::from_utf8_lossy(&out.stderr)
                .lines()
                .last()
                .unwrap_or("")
        ));
    }
    Ok(())
}

fn check_png(png: &Path) {
    let bytes = std::fs::read(png).unwrap();
    assert!(
        bytes.starts_with(b"\x89PNG\r\n\x1a\n"),
        "{} is not a PNG",
        png.display()
    );
    // A blank page compresses to a few kB; the report with its plots is far larger.
    assert!(
        bytes.len() > 50_000,
        "{} is only {} bytes",
        png.display(),
        bytes.len()
    );
}

/// Position of the first `needle` in `hay`, panicking with the needle.
fn at(hay: &str, needle: &str) -> usize {
    hay.find(needle)
        .unwrap_or_else(|| panic!("page lacks {needle:?}"))
}

#[test]
fn report_pages_lead_with_the_diagnosis_and_render_in_a_browser() {
    let setup = load_setup(&root().join("config/machines/tg9.toml")).unwrap();
    let mut reader = TraceReader::open(&[root().join("replay/b8_increasing.mcap")]).unwrap();
    let mut out = Vec::new();
    let mut data = ReportData::new();
    let (_, monitor) = replay(setup, &mut reader, &mut out, Some(&mut data), |_, _| {}).unwrap();
    let events: Vec<Event> = String::from_utf8(out)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();

    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("report_screens");
    std::fs::create_dir_all(&dir).unwrap();
    let replay_dir = dir.join("replay");
    data.write(&replay_dir).unwrap();
    let index = std::fs::read_to_string(replay_dir.join("index.html")).unwrap();

    // The live page of the same Monitor, with the last few level changes only: the
    // history starts in the middle of a level.
    let status = monitor.status("tg1").unwrap();
    let levels: Vec<_> = events
        .iter()
        .filter(|e| e.level != e.previous_level)
        .map(|e| (e.stamp_ns, e.level))
        .collect();
    let live = live_page(
        &monitor,
        &status,
        levels,
        events.clone(),
        events.len() as u64,
    )
    .unwrap();
    let live_path = dir.join("live.html");
    std::fs::write(&live_path, &live).unwrap();

    for page in [&index, &live] {
        // Diagnosis first, then the timeline, then the probes.
        let d = at(page, "<h3>Diagnosis</h3>");
        assert!(d < at(page, "level timeline"));
        assert!(d < at(page, "<h3>Probe "));
        assert!(page.contains("B8-journal"), "the best candidate is named");
        // How well it matches: the ranking's columns, and its score in the finding.
        assert!(page.contains("<th>shape correlation</th><th>match score</th>"));
        assert!(
            page.contains("best candidate <b>B8-journal</b> (match score "),
            "the match of the best candidate is stated"
        );
        // Probes by spiral radius: B8 (at the hot spot's bearing) before B1.
        let b8 = at(page, "<h3>Probe B8").min(at(page, "<h3>Probe B9"));
        assert!(
            b8 < at(page, "<h3>Probe B1X"),
            "probes are not ordered by |B|"
        );
    }

    let Some(browser) = chromium() else {
        eprintln!(
            "SKIPPED the browser half: no Chromium found (install the OS package `chromium`, as .ci/run does)"
        );
        return;
    };
    let shots = [
        (
            replay_dir.join("index.html"),
            dir.join("replay_top.png"),
            "1280,1400",
        ),
        (
            replay_dir.join("index.html"),
            dir.join("replay_full.png"),
            "1280,6000",
        ),
        (live_path.clone(), dir.join("live_top.png"), "1280,1400"),
    ];
    for (page, png, size) in &shots {
        match screenshot(&browser, page, png, size) {
            Ok(()) => {
                check_png(png);
                eprintln!("screenshot: {}", png.display());
            }
            Err(e) if e.contains("sandbox") || e.contains("display") => {
                eprintln!("SKIPPED the browser half: Chromium cannot run here ({e})");
                return;
            }
            Err(e) => panic!("Chromium failed on {}: {e}", page.display()),
        }
    }
}
