//! "Did you mean": the nearest known name to a misspelt one, as clap suggests for flags, for
//! the names the rig reads from files (scenario keys, figures of pass criteria).

/// The edit distance (insertions, deletions, substitutions, and a swap of two neighbours)
/// between `a` and `b`.
fn distance(a: &str, b: &str) -> usize {
    let (a, b): (Vec<char>, Vec<char>) = (a.chars().collect(), b.chars().collect());
    let mut d = vec![vec![0usize; b.len() + 1]; a.len() + 1];
    for (i, row) in d.iter_mut().enumerate() {
        row[0] = i;
    }
    for (j, cell) in d[0].iter_mut().enumerate() {
        *cell = j;
    }
    for i in 1..=a.len() {
        for j in 1..=b.len() {
            let cost = usize::from(a[i - 1] != b[j - 1]);
            let mut best = (d[i - 1][j] + 1).min(d[i][j - 1] + 1).min(d[i - 1][j - 1] + cost);
            if i > 1 && j > 1 && a[i - 1] == b[j - 2] && a[i - 2] == b[j - 1] {
                best = best.min(d[i - 2][j - 2] + 1);
            }
            d[i][j] = best;
        }
    }
    d[a.len()][b.len()]
}

/// The known name nearest to `word`, when it is near enough to be a slip (at most a third of
/// its letters off, at least one).
pub fn nearest<'a>(word: &str, known: impl IntoIterator<Item = &'a str>) -> Option<&'a str> {
    let limit = (word.chars().count() / 3).max(1);
    known
        .into_iter()
        .map(|k| (distance(word, k), k))
        .filter(|(d, _)| *d <= limit)
        .min_by_key(|(d, _)| *d)
        .map(|(_, k)| k)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_slip_finds_its_name_and_a_stranger_none() {
        let keys = ["duration", "rate_hz", "delay_meas", "delay_cmd"];
        assert_eq!(nearest("duraton", keys), Some("duration"));
        assert_eq!(nearest("rate_zh", keys), Some("rate_hz"));
        assert_eq!(nearest("delay_mes", keys), Some("delay_meas"));
        assert_eq!(nearest("colour", keys), None);
        assert_eq!(nearest("p99_99x", ["p50", "p99", "p99_9", "p99_99"]), Some("p99_99"));
    }
}
