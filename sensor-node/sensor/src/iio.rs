//! Linux IIO illuminance files: the pure value parser and the one-time device lookup.
//!
//! The kernel exposes a light sensor as `/sys/bus/iio/devices/iio:deviceN/in_illuminance_raw`
//! (an integer, sometimes `in_illuminance_input` in lux, sometimes a decimal); each read of
//! the file is a fresh sample. The node reads the file once per period and converts the
//! number with `(raw + offset) * scale`.

use std::path::{Path, PathBuf};

/// Where the kernel lists IIO devices.
pub const IIO_DEVICES_DIR: &str = "/sys/bus/iio/devices";

/// The file name of a raw illuminance channel.
pub const ILLUMINANCE_RAW: &str = "in_illuminance_raw";

/// Why an IIO sample could not be taken.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum IioReadError {
    /// The file could not be read (missing device, permissions, I/O error).
    #[error("cannot read {path}: {reason}")]
    Unreadable {
        /// The file.
        path: PathBuf,
        /// The OS error.
        reason: String,
    },
    /// The content is not a finite number.
    #[error("{path} holds {text:?}, not a number")]
    Unparsable {
        /// The file.
        path: PathBuf,
        /// What it held (trimmed, at most 32 characters).
        text: String,
    },
}

/// Parses the text of an IIO value file: an integer or decimal number with optional
/// surrounding whitespace (the kernel ends it with a newline). `None` for anything else,
/// including `nan` and `inf`.
///
/// ```
/// use sensor::iio::parse_iio_value;
/// assert_eq!(parse_iio_value("1234\n"), Some(1234.0));
/// assert_eq!(parse_iio_value(" 0.5 "), Some(0.5));
/// assert_eq!(parse_iio_value("dark"), None);
/// ```
#[must_use]
pub fn parse_iio_value(text: &str) -> Option<f64> {
    text.trim().parse::<f64>().ok().filter(|v| v.is_finite())
}

/// Turns the text of an IIO file read from `path` into `(raw + offset) * scale`.
///
/// # Errors
/// [`IioReadError::Unparsable`] if the text is not a finite number.
///
/// ```
/// use std::path::Path;
/// use sensor::iio::iio_reading;
/// // (100 + 20) * 0.5 = 60
/// assert_eq!(iio_reading(Path::new("f"), "100\n", 0.5, 20.0), Ok(60.0));
/// ```
pub fn iio_reading(path: &Path, text: &str, scale: f64, offset: f64) -> Result<f64, IioReadError> {
    match parse_iio_value(text) {
        Some(raw) => Ok((raw + offset) * scale),
        None => Err(IioReadError::Unparsable { path: path.to_owned(), text: text.trim().chars().take(32).collect() }),
    }
}

/// The first (by name) `<dir>/*/in_illuminance_raw` that exists, e.g. with
/// `dir = /sys/bus/iio/devices`. `None` if the directory cannot be listed or holds none.
#[must_use]
pub fn find_illuminance_file(dir: &Path) -> Option<PathBuf> {
    let mut devices: Vec<PathBuf> = std::fs::read_dir(dir)
        .ok()?
        .flatten()
        .map(|e| e.path().join(ILLUMINANCE_RAW))
        .filter(|p| p.is_file())
        .collect();
    devices.sort();
    devices.into_iter().next()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn integer_with_newline_parses() {
        assert_eq!(parse_iio_value("42\n"), Some(42.0));
    }

    #[test]
    fn float_parses() {
        assert_eq!(parse_iio_value("3.25"), Some(3.25));
        assert_eq!(parse_iio_value("1e3\n"), Some(1000.0));
    }

    #[test]
    fn negative_parses_and_is_left_to_the_core() {
        // The core skips and counts values <= 0; the parser only reads numbers.
        assert_eq!(parse_iio_value("-7\n"), Some(-7.0));
    }

    #[test]
    fn garbage_empty_and_non_finite_are_refused() {
        for text in ["", "\n", "abc", "12 lux", "nan", "inf", "0x10"] {
            assert_eq!(parse_iio_value(text), None, "{text:?}");
        }
    }

    #[test]
    fn offset_is_added_before_scaling() {
        // (10 - 2) * 0.25 = 2
        assert_eq!(iio_reading(Path::new("f"), "10", 0.25, -2.0), Ok(2.0));
    }

    #[test]
    fn unparsable_text_names_the_file() {
        let e = iio_reading(Path::new("/dev/lux"), "oops\n", 1.0, 0.0).unwrap_err();
        assert_eq!(e, IioReadError::Unparsable { path: "/dev/lux".into(), text: "oops".into() });
        assert!(e.to_string().contains("/dev/lux"));
    }

    #[test]
    fn first_illuminance_file_by_device_name_is_found() {
        let dir = std::env::temp_dir().join(format!("sensor-node-iio-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        for dev in ["iio:device1", "iio:device0", "iio:device2"] {
            std::fs::create_dir_all(dir.join(dev)).unwrap();
        }
        // device0 has no illuminance channel; device1 and device2 have one.
        std::fs::write(dir.join("iio:device1").join(ILLUMINANCE_RAW), "5\n").unwrap();
        std::fs::write(dir.join("iio:device2").join(ILLUMINANCE_RAW), "6\n").unwrap();
        assert_eq!(find_illuminance_file(&dir), Some(dir.join("iio:device1").join(ILLUMINANCE_RAW)));
        std::fs::remove_dir_all(&dir).unwrap();
        assert_eq!(find_illuminance_file(&dir), None);
    }
}
