//! Rosin as a CLAP/VST3 instrument (work in progress: see issue 4).
