//! Messages on one line: every error of the engine and the binaries is one
//! line on stderr, whatever the parser (TOML, a child's log) wrote.

/// Folds a multi-line message onto one line (runs of white space become
/// one space).
pub fn one_line(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lines_and_runs_of_space_fold_into_single_spaces() {
        assert_eq!(
            one_line("TOML parse error at line 1\n  |\n1 | x =\n  |    ^\n"),
            "TOML parse error at line 1 | 1 | x = | ^"
        );
        assert_eq!(one_line("  one\tline  "), "one line");
        assert_eq!(one_line(""), "");
    }
}
