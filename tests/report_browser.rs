//! The report pages in a real browser: `replay --report`'s index.html and the live
//! report of the demo trace, rendered by headless Chromium (installed by `.ci/run`),
//! screenshotted into `$CARGO_TARGET_TMPDIR/report_screens/` for people to look at.
//! Skipped, saying so, where no Chromium can run. The page structure (diagnosis first,
//! events with links to the probes they concern, probes by spiral radius) and that no
//! plot draws outside its frame are checked on the HTML whether or not a browser is
//! there.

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

/// Every `href="#x"` of the page has its `id="x"`; no event row links to more than
/// three probes (a spiral, one exponent shared by every probe, says "all N probes").
fn events_link_only_to_the_probes_they_concern(page: &str) {
    for part in page.split("href=\"#").skip(1) {
        let id = part.split('"').next().unwrap();
        assert!(page.contains(&format!("id=\"{id}\"")), "no anchor {id}");
    }
    let table = &page[at(page, "<div class=\"events\">")..];
    let table = &table[..at(table, "</table>")];
    let rows: Vec<&str> = table.split("<tr>").skip(2).collect();
    assert!(rows.len() > 3, "{} event rows", rows.len());
    for row in &rows {
        let links = row.matches("href=\"#probe-").count();
        assert!(links <= 3, "an event row links {links} probes: {row}");
    }
    assert!(
        rows.iter().any(|r| r.contains("all 18 probes</a>")),
        "the spiral events concern the machine's probes as a whole"
    );
}

/// Numbers of attribute `name` in `s` (`name="1.5"`).
fn attrs(s: &str, name: &str) -> Vec<f64> {
    format!(" {s}")
        .split(&format!(" {name}=\""))
        .skip(1)
        .map(|p| p.split('"').next().unwrap().parse().unwrap())
        .collect()
}

/// The points of every polyline in `s`.
fn polyline_points(s: &str) -> Vec<(f64, f64)> {
    s.split("<polyline points=\"")
        .skip(1)
        .flat_map(|p| {
            p.split('"')
                .next()
                .unwrap()
                .split_whitespace()
                .map(|xy| {
                    let (x, y) = xy.split_once(',').unwrap();
                    (x.parse().unwrap(), y.parse().unwrap())
                })
                .collect::<Vec<_>>()
        })
        .collect()
}

/// Each APHT panel's data lie inside its frame (the clip rectangle the plot declares),
/// and the polar plot's curves inside its outermost ring.
fn nothing_is_drawn_outside_the_plot_frames(page: &str) {
    let svgs: Vec<&str> = page
        .split("<svg")
        .skip(1)
        .map(|s| s.split("</svg>").next().unwrap())
        .collect();
    let mut apht = 0;
    let mut polar = 0;
    for svg in svgs {
        if svg.contains("(APHT)") {
            apht += 1;
            for which in ["amplitude", "phase"] {
                let clip = &svg[at(svg, "<clipPath id=\"clip-")..];
                let clip = if which == "phase" {
                    &clip[at(&clip[1..], "<clipPath")..]
                } else {
                    clip
                };
                let rect = &clip[..at(clip, "/>")];
                let (x, y) = (attrs(rect, "x")[0], attrs(rect, "y")[0]);
                let (w, h) = (attrs(rect, "width")[0], attrs(rect, "height")[0]);
                let g = &svg[at(svg, &format!("<g class=\"{which}\""))..];
                let g = &g[..at(g, "</g>")];
                let pts = polyline_points(g);
                assert!(!pts.is_empty(), "nothing drawn in the {which} panel");
                for (px, py) in pts {
                    assert!(
                        (x - 0.05..=x + w + 0.05).contains(&px)
                            && (y - 0.05..=y + h + 0.05).contains(&py),
                        "APHT {which} point ({px}, {py}) outside its frame x {x}+{w}, y {y}+{h}"
                    );
                }
            }
        } else if svg.contains("1X polar trend") {
            polar += 1;
            let rings: Vec<&str> = svg
                .split("<circle ")
                .skip(1)
                .filter(|c| c.contains(r##"fill="none" stroke="#ccc""##))
                .collect();
            let outer = rings.last().expect("rings");
            let (cx, cy, r) = (
                attrs(outer, "cx")[0],
                attrs(outer, "cy")[0],
                attrs(outer, "r")[0],
            );
            for (px, py) in polyline_points(svg) {
                assert!(
                    (px - cx).hypot(py - cy) <= r + 0.2,
                    "polar point ({px}, {py}) outside the outer ring"
                );
            }
        }
    }
    assert!(
        apht >= 18 && polar >= 18,
        "{apht} APHT and {polar} polar plots"
    );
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

    assert!(index.contains("<title>spiralwatch replay report</title>"));
    assert!(
        live.contains("<title>spiralwatch live report: tg1, level "),
        "the live page says it is the live report"
    );
    assert!(!live.contains("replay report"));
    // The replay report's pictures are files beside index.html, the live page's inline.
    let mut replay_svgs = String::new();
    for e in std::fs::read_dir(&replay_dir).unwrap().flatten() {
        if e.path().extension().is_some_and(|x| x == "svg") {
            replay_svgs.push_str(&std::fs::read_to_string(e.path()).unwrap());
        }
    }
    for (page, pictures) in [(&index, &replay_svgs), (&live, &live)] {
        // Diagnosis first, then the timeline, the events, the probes.
        let d = at(page, "<h3>Diagnosis</h3>");
        assert!(d < at(page, "level timeline"));
        assert!(at(page, "level timeline") < at(page, "<h3 id=\"events-tg1\">Events</h3>"));
        assert!(at(page, "<h3 id=\"events-tg1\">Events</h3>") < at(page, "\">Probe "));
        assert!(page.contains("B8-journal"), "the best candidate is named");
        // How well it matches: the ranking's columns, and its score in the finding;
        // the score is explained in words, not as a formula.
        assert!(page.contains("<th>shape correlation</th><th>match score</th>"));
        assert!(
            page.contains("best candidate <b>B8-journal</b> (match score "),
            "the match of the best candidate is stated"
        );
        assert!(!page.contains("exp(-(d/3)"), "no formula in the diagnosis");
        // Probes by spiral radius: B8 (at the hot spot's bearing) before B1.
        let b8 = at(page, "\">Probe B8").min(at(page, "\">Probe B9"));
        assert!(
            b8 < at(page, "\">Probe B1X"),
            "probes are not ordered by |B|"
        );
        events_link_only_to_the_probes_they_concern(page);
        // A steady speed is one figure.
        assert!(pictures.contains("speed 3000 rpm; blue measured"));
        assert!(!pictures.contains("3000 to 3000 rpm"));
        nothing_is_drawn_outside_the_plot_frames(pictures);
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
