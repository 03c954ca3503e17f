//! Numbers as the command line and the viewer print them.

/// A number with an SI prefix: 1234567 -> "1.235M".
pub fn si(x: f64) -> String {
    let (v, p) = match x.abs() {
        a if a >= 1e9 => (x / 1e9, "G"),
        a if a >= 1e6 => (x / 1e6, "M"),
        a if a >= 1e3 => (x / 1e3, "k"),
        _ => (x, ""),
    };
    format!("{v:.3}{p}")
}

/// An error and its causes, joined by ": ", leaving out a cause that its parent's message
/// already repeats (an I/O error wrapped by a library that prints its source too).
pub fn error_chain(e: &anyhow::Error) -> String {
    let mut parts: Vec<String> = Vec::new();
    for cause in e.chain() {
        let text = cause.to_string();
        if !parts.last().is_some_and(|last| last.contains(&text)) {
            parts.push(text);
        }
    }
    parts.join(": ")
}

#[cfg(test)]
mod tests {
    /// An error whose message repeats its source, as exr's and many I/O wrappers do.
    #[derive(Debug)]
    struct Wrapping(std::io::Error);
    impl std::fmt::Display for Wrapping {
        fn fmt(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
            write!(f, "{}", self.0)
        }
    }
    impl std::error::Error for Wrapping {
        fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
            Some(&self.0)
        }
    }

    #[test]
    fn causes_are_not_printed_twice() {
        let io = std::io::Error::from(std::io::ErrorKind::PermissionDenied);
        let e = anyhow::Error::new(Wrapping(io)).context("cannot write out.exr");
        let text = super::error_chain(&e);
        assert_eq!(text.matches("permission denied").count(), 1, "{text}");
        assert!(text.starts_with("cannot write out.exr: "), "{text}");
    }
}
