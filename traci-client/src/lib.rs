//! TraCI client for SUMO: a sans-IO codec (`proto`), a blocking client, a launcher and SUMO provisioning (`sumo`).
pub mod sumo;
