//! Benchmark of `mechatlas::delaunay3` (and CGAL's `Delaunay_triangulation_3` through the bridge
//! when the `cgal` feature is on) on random points and integer lattices.
//!
//! `cargo run --release --example bench_delaunay3 [-- --cases random1e4,lattice50 --no-cgal]`
//!
//! Every (case, implementation) runs in its own subprocess so that its peak resident memory
//! (`VmHWM` from /proc/self/status) is its own. Both implementations get the same points.
//! CGAL's time is that of `delaunay3_reference`, which also sorts the points for duplicate
//! removal and sorts the output canonically (a few % of its total); ours includes building the
//! neighbour array. Columns: wall time, CPU time (user + system, all threads), points per
//! wall second, peak resident memory, finite tetrahedra; `wall×`/`cpu×` are ours / CGAL and
//! `same` says whether the tetrahedron counts agree. Run it on an idle machine: wall times of
//! the two are comparable only under the same load, CPU times somewhat more.

use std::process::Command;
use std::time::Instant;

const ALL_CASES: [&str; 6] = ["random1e4", "random1e5", "random1e6", "lattice50", "lattice100", "physlattice50"];

fn points(case: &str) -> Option<Vec<[f64; 3]>> {
    if let Some(exp) = case.strip_prefix("random1e") {
        let n = 10usize.pow(exp.parse().ok()?);
        let mut s = 0x9E37_79B9_7F4A_7C15u64;
        let mut next = || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        return Some((0..n).map(|_| [next(), next(), next()]).collect());
    }
    // A lattice in physical units with a non-dyadic anisotropic spacing (0.3, 0.3, 0.7): not
    // exactly but nearly degenerate, so the adaptive predicates work hard.
    if let Some(m) = case.strip_prefix("physlattice") {
        let m: usize = m.parse().ok()?;
        let mut v = Vec::with_capacity(m * m * m);
        for i in 0..m {
            for j in 0..m {
                for k in 0..m {
                    v.push([k as f64 * 0.3, j as f64 * 0.3, i as f64 * 0.7]);
                }
            }
        }
        return Some(v);
    }
    if let Some(m) = case.strip_prefix("lattice") {
        let m: usize = m.parse().ok()?;
        let mut v = Vec::with_capacity(m * m * m);
        for i in 0..m {
            for j in 0..m {
                for k in 0..m {
                    v.push([k as f64, j as f64, i as f64]);
                }
            }
        }
        return Some(v);
    }
    None
}

fn peak_rss_mb() -> f64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmHWM:"))
                .and_then(|l| l.split_whitespace().nth(1).and_then(|v| v.parse::<f64>().ok()))
        })
        .map_or(f64::NAN, |kb| kb / 1024.0)
}

/// CPU time (user + system, all threads) of this process in seconds, from /proc/self/stat
/// (clock ticks of 1/100 s). Less sensitive than wall time to other load on a shared machine.
fn cpu_seconds() -> f64 {
    std::fs::read_to_string("/proc/self/stat")
        .ok()
        .and_then(|s| {
            // Fields after the parenthesised command name; utime and stime are fields 14 and 15.
            let rest = &s[s.rfind(')')? + 2..];
            let f: Vec<&str> = rest.split_whitespace().collect();
            Some((f.get(11)?.parse::<f64>().ok()? + f.get(12)?.parse::<f64>().ok()?) / 100.0)
        })
        .unwrap_or(f64::NAN)
}

/// Child process: run one case with one implementation, print `RESULT secs tets peak_mb`.
fn run_child(case: &str, implementation: &str) -> Result<(), String> {
    let p = points(case).ok_or_else(|| format!("unknown case {case}"))?;
    let start = Instant::now();
    let cpu0 = cpu_seconds();
    let tets = match implementation {
        "ours" => mechatlas::delaunay3::delaunay3(&p).map_err(|e| e.to_string())?.tets.len(),
        #[cfg(feature = "cgal")]
        "cgal" => mechatlas::mesher::cgal::delaunay3_reference(&p).map_err(|e| e.to_string())?.len(),
        other => return Err(format!("unknown implementation {other}")),
    };
    let secs = start.elapsed().as_secs_f64();
    let cpu = cpu_seconds() - cpu0;
    println!("RESULT {secs} {tets} {} {cpu}", peak_rss_mb());
    Ok(())
}

struct Measured {
    secs: f64,
    cpu: f64,
    tets: usize,
    peak_mb: f64,
}

fn spawn(case: &str, implementation: &str) -> Result<Measured, String> {
    let exe = std::env::current_exe().map_err(|e| e.to_string())?;
    let out = Command::new(exe)
        .args(["--child", case, implementation])
        .output()
        .map_err(|e| e.to_string())?;
    let stdout = String::from_utf8_lossy(&out.stdout);
    let line = stdout
        .lines()
        .find(|l| l.starts_with("RESULT "))
        .ok_or_else(|| format!("{case}/{implementation} failed: {}", String::from_utf8_lossy(&out.stderr)))?;
    let f: Vec<&str> = line.split_whitespace().collect();
    let parse = |i: usize| f.get(i).and_then(|s| s.parse::<f64>().ok()).ok_or("bad child output");
    Ok(Measured { secs: parse(1)?, tets: parse(2)? as usize, peak_mb: parse(3)?, cpu: parse(4)? })
}

fn main() -> Result<(), String> {
    let args: Vec<String> = std::env::args().collect();
    if args.len() == 4 && args[1] == "--child" {
        return run_child(&args[2], &args[3]);
    }
    let mut cases: Vec<String> = ALL_CASES.iter().map(|s| s.to_string()).collect();
    let mut with_cgal = cfg!(feature = "cgal");
    let mut i = 1;
    while i < args.len() {
        match args[i].as_str() {
            "--cases" => {
                i += 1;
                cases = args.get(i).ok_or("--cases needs a list")?.split(',').map(String::from).collect();
            }
            "--no-cgal" => with_cgal = false,
            other => return Err(format!("unknown argument {other}; use --cases a,b,c and/or --no-cgal")),
        }
        i += 1;
    }
    println!(
        "{:<13} {:>8} | {:>7} {:>7} {:>9} {:>7} {:>8} | {:>7} {:>7} {:>7} {:>8} | {:>6} {:>6} {:>5}",
        "case", "points", "ours s", "cpu s", "pts/s", "peak MB", "tets", "CGAL s", "cpu s", "peak MB", "tets",
        "wall×", "cpu×", "same"
    );
    for case in &cases {
        let n = points(case).ok_or_else(|| format!("unknown case {case}; known: {ALL_CASES:?}"))?.len();
        let ours = spawn(case, "ours")?;
        let cgal = if with_cgal { Some(spawn(case, "cgal")?) } else { None };
        let dash = || "-".to_string();
        let (cs, cc, cm, ct, rw, rc, same) = match &cgal {
            Some(c) => (
                format!("{:.3}", c.secs),
                format!("{:.2}", c.cpu),
                format!("{:.0}", c.peak_mb),
                c.tets.to_string(),
                format!("{:.2}", ours.secs / c.secs),
                format!("{:.2}", ours.cpu / c.cpu),
                if c.tets == ours.tets { "yes" } else { "no" }.to_string(),
            ),
            None => (dash(), dash(), dash(), dash(), dash(), dash(), dash()),
        };
        println!(
            "{:<13} {:>8} | {:>7.3} {:>7.2} {:>9.0} {:>7.0} {:>8} | {:>7} {:>7} {:>7} {:>8} | {:>6} {:>6} {:>5}",
            case, n, ours.secs, ours.cpu, n as f64 / ours.secs, ours.peak_mb, ours.tets, cs, cc, cm, ct, rw, rc, same
        );
    }
    Ok(())
}
