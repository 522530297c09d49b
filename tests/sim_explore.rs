use mechatlas::mesh::builders::Doublet;
use mechatlas::sim::*;
use std::collections::BTreeMap;

#[test]
fn explore_doublet() {
    let d0 = Doublet::symmetric(1.0, 0.3);
    let mesh = d0.mesh(48);
    println!("tris {}", mesh.num_triangles());
    let (v1, v2) = d0.volumes();
    let tensions: Tensions = BTreeMap::from([([0, 1], 1.0), ([0, 2], 1.0), ([1, 2], 1.0)]);
    let volumes: Volumes = BTreeMap::from([(1, v1), (2, v2)]);
    for opts in [RelaxOptions { max_iterations: 1500, ..Default::default() }, RelaxOptions { max_iterations: 1500, descent: Descent::Lbfgs{memory:30}, ..Default::default() }] {
        let r = relax(&mesh, &tensions, &volumes, &opts).unwrap();
        let rr = (v1 / (1.125 * std::f64::consts::PI)).cbrt();
        println!("conv {} res {:e} verr {:e} it {} rp {} t {:.2} p {:?} laplace {} tris {} q {}", r.converged, r.force_residual, r.volume_error, r.iterations, r.remesh_passes, r.seconds, r.pressures, 2.0 / rr, r.mesh.num_triangles(), remesh::min_quality(&r.mesh));
    }
}

#[test]
fn explore_cluster() {
    let interval: usize = std::env::var("INTERVAL").map(|s| s.parse().unwrap()).unwrap_or(40);
    let cl: Vec<usize> = std::env::var("CELLS").map(|s| s.split(',').map(|x| x.parse().unwrap()).collect()).unwrap_or(vec![3, 4, 10]);
    for cells in cl {
        let seed: u64 = std::env::var("SEED").map(|s| s.parse().unwrap()).unwrap_or(1);
        let spec = SceneSpec { cells, seed, triangles: 5000, options: RelaxOptions { max_iterations: 3000, remesh_interval: interval, force_tolerance: 1e-5, ..Default::default() }, ..Default::default() };
        let t = std::time::Instant::now();
        match simulate(&spec) {
            Ok(r) => println!("cells {cells} conv {} res {:e} verr {:e} it {} rp {} t {:.2} attempt {} tris {} q {} lines {} p {:?}", r.relaxed.converged, r.relaxed.force_residual, r.relaxed.volume_error, r.relaxed.iterations, r.relaxed.remesh_passes, t.elapsed().as_secs_f64(), r.attempt, r.relaxed.mesh.num_triangles(), remesh::min_quality(&r.relaxed.mesh), r.relaxed.mesh.topology().lines.len(), r.relaxed.pressures),
            Err(e) => println!("cells {cells} error {e}"),
        }
    }
}

#[test]
fn explore_quality() {
    let spec = SceneSpec { cells: 4, seed: 1, triangles: 5000, options: RelaxOptions { max_iterations: 800, remesh_interval: 20, force_tolerance: 1e-5, ..Default::default() }, ..Default::default() };
    let r = simulate(&spec).unwrap();
    let m = &r.relaxed.mesh;
    let topo = m.topology();
    let mask = topo.junction_vertex_mask();
    let pts: std::collections::HashSet<u32> = topo.points.iter().map(|p| p.vertex).collect();
    let x = m.vertices();
    let mut q: Vec<(f64, usize)> = m.triangles().iter().enumerate().map(|(i, t)| (remesh::triangle_quality(x[t[0] as usize], x[t[1] as usize], x[t[2] as usize]), i)).collect();
    q.sort_by(|a, b| a.0.total_cmp(&b.0));
    let count_bad = q.iter().filter(|a| a.0 < 0.2).count();
    println!("bad {count_bad} of {} ; res {}", q.len(), r.relaxed.force_residual);
    for &(qq, t) in q.iter().take(12) {
        let tri = m.triangles()[t];
        let cls: Vec<&str> = tri.iter().map(|&v| if pts.contains(&v) { "P" } else if mask[v as usize] { "L" } else { "S" }).collect();
        let l: Vec<f64> = (0..3).map(|k| { let a = x[tri[k] as usize]; let b = x[tri[(k+1)%3] as usize]; ((a[0]-b[0]).powi(2)+(a[1]-b[1]).powi(2)+(a[2]-b[2]).powi(2)).sqrt() }).collect();
        println!("q {qq:.4} {:?} {:?} lens {:?} val {:?}", m.materials()[t], cls, l, tri.iter().map(|&v| topo.vertex_triangles(v).len()).collect::<Vec<_>>());
    }
}

#[test]
fn explore_initial() {
    for cells in [3usize, 4, 10] {
        let mut rng = mechatlas::sim::rng::SplitMix64::new(1);
        let c = scene::place_centres(cells, 1.0, &mut rng);
        let m = scene::cluster_mesh(&c, 1.0, 5000).unwrap();
        let topo = m.topology();
        let short: Vec<(Vec<u32>, usize)> = topo.lines.iter().filter(|l| l.edges.len() <= 4).map(|l| (l.materials.clone(), l.edges.len())).collect();
        println!("cells {cells} lines {} points {} short {:?}", topo.lines.len(), topo.points.len(), short);
        println!("points {:?}", topo.points.iter().map(|p| p.materials.clone()).collect::<Vec<_>>());
    }
}

#[test]
fn explore_edges() {
    let spec = SceneSpec { cells: 4, seed: 1, triangles: 5000, options: RelaxOptions { max_iterations: 400, force_tolerance: 1e-5, ..Default::default() }, ..Default::default() };
    let r = simulate(&spec).unwrap();
    let m = &r.relaxed.mesh;
    let topo = m.topology();
    let mask = topo.junction_vertex_mask();
    let pts: std::collections::HashSet<u32> = topo.points.iter().map(|p| p.vertex).collect();
    let x = m.vertices();
    let cls = |v: u32| if pts.contains(&v) { "P".to_string() } else if mask[v as usize] { format!("L{:?}", topo.lines.iter().position(|l| l.vertices.contains(&v))) } else { "S".into() };
    for (e, &[u, v]) in topo.edges.iter().enumerate() {
        let a = x[u as usize]; let b = x[v as usize];
        let l = ((a[0]-b[0]).powi(2)+(a[1]-b[1]).powi(2)+(a[2]-b[2]).powi(2)).sqrt();
        if l < 2e-3 {
            let line = topo.edge_line[e];
            println!("edge {u}-{v} len {l:.2e} {} {} tris {} line {} line_edges {}", cls(u), cls(v), topo.edge_triangles(e as u32).len(), line as i64, if line != u32::MAX { topo.lines[line as usize].edges.len() } else { 0 });
        }
    }
    for l in &topo.lines { println!("line {:?} edges {} closed {}", l.materials, l.edges.len(), l.closed); }
}

#[test]
fn explore_remesh_only() {
    let mut rng = mechatlas::sim::rng::SplitMix64::new(1);
    let c = scene::place_centres(4, 1.0, &mut rng);
    let mut m = scene::cluster_mesh(&c, 1.0, 5000).unwrap();
    let opts = RemeshOptions { target_edge_length: Some(0.2021), ..Default::default() };
    for pass in 0..15 {
        let (n, rep) = remesh::remesh(&m, &opts).unwrap();
        m = n;
        println!("pass {pass} {rep:?} tris {}", m.num_triangles());
    }
}
