//! Request encoders: each appends one command to a message buffer. Encoders never fail; the
//! caller starts and finishes the message with `frame::begin_message` / `frame::finish_message`.

use super::constants as c;
use super::frame::write_command;
use super::typed::Domain;
use super::writer as w;

/// Begin time meaning "from now on" (SUMO's `INVALID_DOUBLE_VALUE`).
pub const SUBSCRIBE_BEGIN: f64 = c::INVALID_DOUBLE_VALUE;
/// End time meaning "forever"; Python traci 1.28 sends `INVALID_DOUBLE_VALUE` here too.
pub const SUBSCRIBE_END: f64 = c::INVALID_DOUBLE_VALUE;

/// `getVersion`.
pub fn get_version(out: &mut Vec<u8>) {
    write_command(out, c::CMD_GETVERSION, |_| {});
}

/// `setOrder(order)`: this client's rank among several clients.
pub fn set_order(out: &mut Vec<u8>, order: i32) {
    write_command(out, c::CMD_SETORDER, |o| w::put_i32(o, order));
}

/// `simulationStep(target)`: advance to `target` seconds (0 = one step).
pub fn simulation_step(out: &mut Vec<u8>, target: f64) {
    write_command(out, c::CMD_SIMSTEP, |o| w::put_f64(o, target));
}

/// `close`.
pub fn close(out: &mut Vec<u8>) {
    write_command(out, c::CMD_CLOSE, |_| {});
}

/// `load(args)`: restart SUMO with new command-line arguments.
pub fn load<S: AsRef<str>>(out: &mut Vec<u8>, args: &[S]) {
    write_command(out, c::CMD_LOAD, |o| w::put_typed_string_list(o, args));
}

/// A GET of `var` of object `id`; `params` appends typed parameters (or nothing).
pub fn get(
    out: &mut Vec<u8>,
    domain: Domain,
    var: u8,
    id: &str,
    params: impl FnOnce(&mut Vec<u8>),
) {
    write_command(out, domain.get, |o| {
        o.push(var);
        w::put_string(o, id);
        params(o);
    });
}

/// A SET of `var` of object `id`; `value` appends the typed value.
pub fn set(out: &mut Vec<u8>, domain: Domain, var: u8, id: &str, value: impl FnOnce(&mut Vec<u8>)) {
    write_command(out, domain.set, |o| {
        o.push(var);
        w::put_string(o, id);
        value(o);
    });
}

/// A variable subscription to `vars` of `id` (an empty list unsubscribes).
pub fn subscribe(out: &mut Vec<u8>, domain: Domain, id: &str, vars: &[u8], begin: f64, end: f64) {
    write_command(out, domain.subscribe, |o| {
        w::put_f64(o, begin);
        w::put_f64(o, end);
        w::put_string(o, id);
        put_var_list(o, vars);
    });
}

/// A context subscription: `vars` of every `target` object within `range` metres of `id`.
#[allow(clippy::too_many_arguments)]
pub fn subscribe_context(
    out: &mut Vec<u8>,
    domain: Domain,
    id: &str,
    target: Domain,
    range: f64,
    vars: &[u8],
    begin: f64,
    end: f64,
) {
    write_command(out, domain.context, |o| {
        w::put_f64(o, begin);
        w::put_f64(o, end);
        w::put_string(o, id);
        o.push(target.get);
        w::put_f64(o, range);
        put_var_list(o, vars);
    });
}

fn put_var_list(o: &mut Vec<u8>, vars: &[u8]) {
    // The count is one byte on the wire; longer lists are cut rather than corrupting the frame.
    let n = vars.len().min(255);
    o.push(n as u8);
    o.extend_from_slice(&vars[..n]);
}
