//! DreamrHHP episode JSON: streaming reader and writer.
