//! Build script: compiles the CGAL C++ baseline (`cpp/`) when the cargo feature `cgal` is on.
//!
//! Header choice (first that has `CGAL/version.h`): the env var `CGAL_INCLUDE_DIR`, then the
//! project-local `.deps/cgal-6.0.1/usr/include` (fetched by `scripts/fetch-cgal.sh`), then the
//! system headers (Debian 12: CGAL 5.5.1). `CGAL_VERSION_NR` of the chosen headers decides
//! whether triple-line protection (`CGAL::Mesh_3::Detect_features_in_image`, CGAL ≥ 5.6) is
//! available; if so the Rust cfg `cgal_features` is set, otherwise a cargo warning says why.
//!
//! The C++ is always built with `-O2 -DNDEBUG -frounding-math` whatever the cargo profile:
//! CGAL at -O0 runs ~9× slower, and its interval filters rely on `-frounding-math`.
//! Mesh_3 and Delaunay_triangulation_3 are separate translation units compiled on two
//! threads (cc is built without its `parallel` feature here).

fn main() {
    println!("cargo::rustc-check-cfg=cfg(cgal_features)");
    if std::env::var_os("CARGO_FEATURE_CGAL").is_none() {
        return;
    }
    #[cfg(feature = "cgal")]
    cgal::build();
}

#[cfg(feature = "cgal")]
mod cgal {
    use std::path::{Path, PathBuf};

    /// The flags shared by every CGAL translation unit (a macro: `cc::Build` is only reachable
    /// through cxx-build's return type, and `cc` is not a direct dependency).
    macro_rules! configure {
        ($b:expr, $include_dir:expr) => {{
            $b.std("c++17")
                .include("cpp")
                .opt_level(2)
                .debug(false)
                .define("NDEBUG", None)
                .define("CGAL_NDEBUG", None)
                .flag("-frounding-math")
                .flag_if_supported("-Wno-deprecated-declarations")
                .warnings(false);
            if let Some(dir) = $include_dir {
                $b.include(dir);
            }
        }};
    }

    /// First CGAL version with `Detect_features_in_image` (5.6.0), in `CGAL_VERSION_NR` form
    /// 1 · 10⁹ + major · 10⁷ + minor · 10⁵ + patch · 10⁴ + release.
    const FIRST_WITH_FEATURES: u64 = 1_050_600_000;
    const LOCAL_HEADERS: &str = ".deps/cgal-6.0.1/usr/include";

    pub fn build() {
        let manifest = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").expect("cargo sets CARGO_MANIFEST_DIR"));
        println!("cargo:rerun-if-changed=cpp");
        println!("cargo:rerun-if-changed=src/mesher/cgal/ffi.rs");
        println!("cargo:rerun-if-env-changed=CGAL_INCLUDE_DIR");

        let (include_dir, origin) = choose_headers(&manifest);
        let version_h = match &include_dir {
            Some(dir) => dir.join("CGAL/version.h"),
            None => PathBuf::from("/usr/include/CGAL/version.h"),
        };
        if include_dir.is_some() {
            // The fetched headers can be replaced by a re-run of scripts/fetch-cgal.sh.
            println!("cargo:rerun-if-changed={}", version_h.display());
        } else if manifest.join(".deps").is_dir() {
            // So that unpacking the 6.0.1 headers later triggers a rebuild.
            println!("cargo:rerun-if-changed=.deps");
        }
        let text = std::fs::read_to_string(&version_h).unwrap_or_else(|e| {
            panic!(
                "cannot read {} ({e}): install CGAL (`apt-get install libcgal-dev libgmp-dev libmpfr-dev libboost-dev`), \
                 run scripts/fetch-cgal.sh, set CGAL_INCLUDE_DIR, or build with --no-default-features",
                version_h.display()
            )
        });
        let version_nr = parse_define(&text, "CGAL_VERSION_NR")
            .and_then(|v| v.parse::<u64>().ok())
            .unwrap_or_else(|| panic!("no numeric CGAL_VERSION_NR in {}", version_h.display()));
        let version = parse_define(&text, "CGAL_VERSION").unwrap_or_else(|| "?".into());
        if version_nr >= FIRST_WITH_FEATURES {
            println!("cargo:rustc-cfg=cgal_features");
        } else {
            println!(
                "cargo:warning=CGAL {version} ({origin}) has no Detect_features_in_image (needs >= 5.6): the CGAL mesher \
                 cannot protect triple junction lines (they zig-zag, +20-34 % length). Run scripts/fetch-cgal.sh for 6.0.1."
            );
        }

        // Mesh_3 on its own thread: it is the long pole (~40-60 s of CPU, ~3 GB of RAM).
        let mesh_thread = {
            let include_dir = include_dir.clone();
            std::thread::spawn(move || {
                let mut b = cxx_build::bridges(std::iter::empty::<&Path>());
                configure!(b, include_dir.as_deref());
                b.file("cpp/mesh3.cpp").cargo_metadata(false).compile("mechatlas_cgal_mesh3");
            })
        };
        let mut b = cxx_build::bridge("src/mesher/cgal/ffi.rs");
        configure!(b, include_dir.as_deref());
        b.file("cpp/bridge.cpp")
            .file("cpp/delaunay3.cpp")
            .cargo_metadata(false)
            .compile("mechatlas_cgal_bridge");
        if mesh_thread.join().is_err() {
            panic!("compiling cpp/mesh3.cpp failed (see the compiler output above)");
        }

        // cargo_metadata(false) above keeps cc from adding rerun-if-env-changed lines for every
        // compiler variable; the link lines are given here, in dependency order.
        let out_dir = std::env::var("OUT_DIR").expect("cargo sets OUT_DIR");
        println!("cargo:rustc-link-search=native={out_dir}");
        println!("cargo:rustc-link-lib=static=mechatlas_cgal_bridge");
        println!("cargo:rustc-link-lib=static=mechatlas_cgal_mesh3");
        println!("cargo:rustc-link-lib=mpfr");
        println!("cargo:rustc-link-lib=gmp");
        println!("cargo:rustc-link-lib=stdc++");
    }


    /// `(include dir to pass with -I, or None for the system headers; a description)`.
    fn choose_headers(manifest: &Path) -> (Option<PathBuf>, String) {
        if let Some(dir) = std::env::var_os("CGAL_INCLUDE_DIR") {
            let dir = PathBuf::from(dir);
            if dir.join("CGAL/version.h").is_file() {
                return (Some(dir.clone()), format!("CGAL_INCLUDE_DIR={}", dir.display()));
            }
            println!(
                "cargo:warning=CGAL_INCLUDE_DIR={} has no CGAL/version.h; ignoring it",
                dir.display()
            );
        }
        let local = manifest.join(LOCAL_HEADERS);
        if local.join("CGAL/version.h").is_file() {
            return (Some(local), LOCAL_HEADERS.to_string());
        }
        println!(
            "cargo:warning=CGAL 6.0.1 headers not found in {LOCAL_HEADERS}; falling back to the system CGAL. \
             Run scripts/fetch-cgal.sh (then `touch cpp/mesh3.cpp` if .deps/ did not exist before) to get 6.0.1"
        );
        (None, "system headers".to_string())
    }

    /// The value of `#define NAME VALUE` in a header, if present.
    fn parse_define(text: &str, name: &str) -> Option<String> {
        text.lines().find_map(|line| {
            let mut words = line.split_whitespace();
            (words.next() == Some("#define") && words.next() == Some(name))
                .then(|| words.next().map(str::to_string))
                .flatten()
        })
    }
}
