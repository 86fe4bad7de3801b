//! `scoutflow identify` (placeholder, filled in by the vehicle-model work).
