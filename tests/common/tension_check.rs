//! The tension check shared by the simulator cross-check tests: median, and relative errors of
//! inferred tensions against the drawn ones rescaled to mean 1 (the gauge of SN eq. 18).

use mechatlas::core::LabelPair;
use mechatlas::sim::Tensions;

pub fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 { v[n / 2] } else { 0.5 * (v[n / 2 - 1] + v[n / 2]) }
}

/// Relative errors of inferred tensions against the truth rescaled to mean 1.
pub fn errors(values: &mechatlas::inference::LabelledValues, truth: &Tensions) -> Vec<f64> {
    let mean = truth.values().sum::<f64>() / truth.len() as f64;
    truth
        .iter()
        .map(|(&pair, g)| {
            let inferred = values.get(&LabelPair::key_of(pair)).expect("every interface inferred");
            (inferred - g / mean).abs() / (g / mean)
        })
        .collect()
}
