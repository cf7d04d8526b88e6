//! Value parsers shared by the commands' arguments, so that a value the command cannot use is
//! refused by name before any work starts, never taken and turned into a meaningless number.

/// A length in pixels or a disparity: finite and above 0 (`nan`, `inf`, `0`, `-1` refused).
pub fn positive(s: &str) -> Result<f32, String> {
    match s.parse::<f32>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
        Ok(v) => Err(format!("{v} is not a finite number above 0")),
        Err(e) => Err(format!("{s:?}: {e}")),
    }
}

/// A count of runs, jobs or frames: at least 1.
pub fn at_least_one(s: &str) -> Result<usize, String> {
    match s.parse::<usize>() {
        Ok(0) => Err("0: at least 1 is needed".into()),
        Ok(n) => Ok(n),
        Err(e) => Err(format!("{s:?}: {e}")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_a_command_cannot_use_are_refused() {
        for bad in ["nan", "inf", "-inf", "0", "-1", "x"] {
            assert!(positive(bad).is_err(), "{bad}");
        }
        assert_eq!(positive("192"), Ok(192.0));
        assert_eq!(positive("0.5"), Ok(0.5));
        assert!(at_least_one("0").is_err());
        assert!(at_least_one("-3").is_err());
        assert_eq!(at_least_one("3"), Ok(3));
    }
}
