//! One static light sensor (in progress: issue 4).
