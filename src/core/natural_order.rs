//! Natural order of names, the order of the frames of a time series: names are compared as
//! sequences of text and digit runs, digit runs by their number, so `frame_2` comes before
//! `frame_10` (plain byte order puts `frame_10` first).

use std::cmp::Ordering;

/// The pieces of `name`: maximal runs of ASCII digits and of everything else.
fn runs(name: &str) -> impl Iterator<Item = &str> {
    let mut rest = name;
    std::iter::from_fn(move || {
        let first = rest.chars().next()?;
        let digit = first.is_ascii_digit();
        let end = rest.find(|c: char| c.is_ascii_digit() != digit).unwrap_or(rest.len());
        let (run, tail) = rest.split_at(end);
        rest = tail;
        Some(run)
    })
}

/// Compares two digit runs by value: leading zeros stripped, then the longer run is larger, then
/// digit by digit. Runs of any length compare correctly (no integer overflow).
fn compare_numbers(a: &str, b: &str) -> Ordering {
    let (a, b) = (a.trim_start_matches('0'), b.trim_start_matches('0'));
    a.len().cmp(&b.len()).then_with(|| a.cmp(b))
}

/// Natural order: the runs of `a` and `b` compared pairwise (two digit runs by value, otherwise
/// as text), a name that is a prefix of the other first; names equal in this order (`f01` and
/// `f1`) fall back to plain byte order, so the order is total and deterministic.
pub fn natural_cmp(a: &str, b: &str) -> Ordering {
    let mut ra = runs(a);
    let mut rb = runs(b);
    loop {
        match (ra.next(), rb.next()) {
            (None, None) => return a.cmp(b),
            (None, Some(_)) => return Ordering::Less,
            (Some(_), None) => return Ordering::Greater,
            (Some(x), Some(y)) => {
                let numbers = x.as_bytes()[0].is_ascii_digit() && y.as_bytes()[0].is_ascii_digit();
                let order = if numbers { compare_numbers(x, y) } else { x.cmp(y) };
                if order != Ordering::Equal {
                    return order;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn digit_runs_compare_by_value() {
        let mut names = vec!["frame_10", "frame_2", "frame_1", "frame_02b", "frame_02a", "a", "frame_100000000000000000000000", "frame_9"];
        names.sort_by(|a, b| natural_cmp(a, b));
        assert_eq!(names, ["a", "frame_1", "frame_2", "frame_02a", "frame_02b", "frame_9", "frame_10", "frame_100000000000000000000000"]);
    }

    #[test]
    fn equal_values_fall_back_to_byte_order() {
        assert_eq!(natural_cmp("f01", "f1"), "f01".cmp("f1"));
        assert_eq!(natural_cmp("t", "t1"), Ordering::Less);
        assert_eq!(natural_cmp("t1", "t1"), Ordering::Equal);
    }
}
