//! Subscription results of a simulation step, decoded in one pass into a compact index over the
//! reply bytes: no allocation per value, typed access afterwards. A malformed or foreign result
//! is skipped by its command length and never desynchronises the stream. A context
//! subscription registered with [`SubscriptionResults::register_table`] takes the typed fast
//! path instead ([`super::table`]): its objects go straight into columns.

use super::ProtoError;
use super::constants as c;
use super::frame::read_command;
use super::reader::Reader;
use super::table::{Column, Table, TableView};
use super::typed::{Var, VarError, VarType};
use super::value::Value;
use std::ops::Range;

/// True for the response ids of context subscriptions (classic `0x9?` and the extended domains).
pub fn is_context_response(id: u8) -> bool {
    (c::RESPONSE_SUBSCRIBE_INDUCTIONLOOP_CONTEXT..=c::RESPONSE_SUBSCRIBE_BUSSTOP_CONTEXT)
        .contains(&id)
        || (c::RESPONSE_SUBSCRIBE_PARKINGAREA_CONTEXT..=c::RESPONSE_SUBSCRIBE_OVERHEADWIRE_CONTEXT)
            .contains(&id)
}

/// True for the response ids of variable subscriptions.
pub fn is_variable_response(id: u8) -> bool {
    (c::RESPONSE_SUBSCRIBE_INDUCTIONLOOP_VARIABLE..=c::RESPONSE_SUBSCRIBE_BUSSTOP_VARIABLE)
        .contains(&id)
        || (c::RESPONSE_SUBSCRIBE_PARKINGAREA_VARIABLE
            ..=c::RESPONSE_SUBSCRIBE_OVERHEADWIRE_VARIABLE)
            .contains(&id)
}

#[derive(Debug, Clone)]
struct Sub {
    response: u8,
    id: Range<u32>,
    context_domain: Option<u8>,
    objects: Range<u32>,
    own: bool,
    error: Option<ProtoError>,
}

/// A context subscription decoded by the typed fast path.
#[derive(Debug, Clone)]
struct Registered {
    response: u8,
    object: String,
    table: Table,
    /// Whether this step's reply carried the result (and it decoded).
    present: bool,
}

#[derive(Debug, Clone, Copy)]
struct Obj {
    id: (u32, u32),
    vars: (u32, u32),
}

#[derive(Debug, Clone, Copy)]
struct VarEntry {
    var: u8,
    status: u8,
    at: u32,
}

/// All subscription results of one step (or one immediate subscription answer).
#[derive(Debug, Default)]
pub struct SubscriptionResults {
    buf: Vec<u8>,
    subs: Vec<Sub>,
    objects: Vec<Obj>,
    vars: Vec<VarEntry>,
    own_index: Vec<u32>,
    registry: Vec<(u8, String)>,
    tables: Vec<Registered>,
}

impl SubscriptionResults {
    /// Empty results.
    pub fn new() -> Self {
        Self::default()
    }

    /// Marks `(response id, object id)` as one of ours, so [`Self::iter`] and lookups report it.
    pub fn register(&mut self, response: u8, object: &str) {
        let key = (response, object.to_owned());
        if let Err(pos) = self.registry.binary_search(&key) {
            self.registry.insert(pos, key);
        }
    }

    /// Forgets a subscription registered with [`Self::register`] or [`Self::register_table`].
    pub fn unregister(&mut self, response: u8, object: &str) {
        let key = (response, object.to_owned());
        if let Ok(pos) = self.registry.binary_search(&key) {
            self.registry.remove(pos);
        }
        self.tables
            .retain(|t| (t.response, t.object.as_str()) != (response, object));
    }

    /// Marks the context subscription `(response id, object id)` as ours and decodes its
    /// results through the typed fast path into a [`Table`] of `columns` (read them with
    /// [`Self::table`]; the generic view of that result then has no objects).
    pub fn register_table(&mut self, response: u8, object: &str, columns: &[Column]) {
        self.register(response, object);
        self.tables
            .retain(|t| (t.response, t.object.as_str()) != (response, object));
        self.tables.push(Registered {
            response,
            object: object.to_owned(),
            table: Table::new(columns),
            present: false,
        });
    }

    /// This step's table of the fast-path subscription `(response id, object id)`, if the
    /// reply carried it and it decoded (a result that failed to decode is reported by
    /// [`SubscriptionView::error`] in [`Self::iter_all`]).
    pub fn table(&self, response: u8, object: &str) -> Option<TableView<'_>> {
        self.tables
            .iter()
            .find(|t| t.present && t.response == response && t.object == object)
            .map(|t| t.table.view(&self.buf))
    }

    /// Decodes a simulation step reply's results: `buf[at..]` holds `i32 count` and the results.
    ///
    /// `buf` is swapped in (the previous buffer is handed back through `buf` for reuse). An
    /// error is returned only when the framing itself is broken; a bad result is recorded on
    /// its subscription and decoding continues with the next one.
    pub fn decode_step(&mut self, buf: &mut Vec<u8>, at: usize) -> Result<(), ProtoError> {
        std::mem::swap(&mut self.buf, buf);
        self.subs.clear();
        self.objects.clear();
        self.vars.clear();
        self.own_index.clear();
        for t in &mut self.tables {
            t.present = false;
            t.table.clear();
        }
        let data = std::mem::take(&mut self.buf);
        let res = self.decode_all(&data, at);
        self.buf = data;
        self.build_index();
        res
    }

    fn decode_all(&mut self, data: &[u8], at: usize) -> Result<(), ProtoError> {
        let mut r = Reader::at(data, at);
        let n = r.count("subscription results", 6)?;
        for _ in 0..n {
            let cmd = read_command(&mut r)?;
            let end = r.position();
            let start = end - cmd.content.len();
            let (objs, vars) = (self.objects.len(), self.vars.len());
            let mut cr = Reader::at(&data[..end], start);
            if let Some(t) = self.table_for(cmd.id, cr) {
                self.decode_table(t, cmd.id, &mut cr);
                continue;
            }
            if let Err(e) = self.decode_one(cmd.id, &mut cr) {
                self.objects.truncate(objs);
                self.vars.truncate(vars);
                self.subs.push(Sub {
                    response: cmd.id,
                    id: 0..0,
                    context_domain: None,
                    objects: objs as u32..objs as u32,
                    own: false,
                    error: Some(e),
                });
            }
        }
        Ok(())
    }

    /// The fast-path table this result belongs to, judged from its response id and object id.
    fn table_for(&self, response: u8, mut r: Reader<'_>) -> Option<usize> {
        if self.tables.is_empty() || !is_context_response(response) {
            return None;
        }
        let n = r.count("string", 1).ok()?;
        let id = r.bytes(n).ok()?;
        self.tables
            .iter()
            .position(|t| t.response == response && t.object.as_bytes() == id)
    }

    fn decode_table(&mut self, t: usize, response: u8, r: &mut Reader<'_>) {
        let mut header = || -> Result<(Range<u32>, u8, usize), ProtoError> {
            let id = string_range(r)?;
            Ok((id.0..id.1, r.u8()?, usize::from(r.u8()?)))
        };
        let decoded = header().and_then(|(id, domain, nvars)| {
            self.tables[t].table.decode_objects(r, nvars)?;
            if !r.is_empty() {
                return Err(ProtoError::TrailingBytes {
                    cmd: response,
                    extra: r.remaining(),
                });
            }
            Ok((id, domain))
        });
        let objects = self.objects.len() as u32..self.objects.len() as u32;
        let sub = match decoded {
            Ok((id, domain)) => {
                self.tables[t].present = true;
                Sub {
                    response,
                    id,
                    context_domain: Some(domain),
                    objects,
                    own: false,
                    error: None,
                }
            }
            Err(e) => {
                self.tables[t].table.clear();
                Sub {
                    response,
                    id: 0..0,
                    context_domain: None,
                    objects,
                    own: false,
                    error: Some(e),
                }
            }
        };
        self.subs.push(sub);
    }

    fn decode_one(&mut self, response: u8, r: &mut Reader<'_>) -> Result<(), ProtoError> {
        let context = if is_context_response(response) {
            true
        } else if is_variable_response(response) {
            false
        } else {
            return Err(ProtoError::UnknownSubscription(response));
        };
        let id = string_range(r)?;
        let context_domain = if context { Some(r.u8()?) } else { None };
        let nvars = usize::from(r.u8()?);
        let first_obj = self.objects.len() as u32;
        if context {
            let nobj = r.count("context objects", 4)?;
            for _ in 0..nobj {
                let oid = string_range(r)?;
                self.read_vars(r, oid, nvars)?;
            }
        } else {
            self.read_vars(r, id, nvars)?;
        }
        if !r.is_empty() {
            return Err(ProtoError::TrailingBytes {
                cmd: response,
                extra: r.remaining(),
            });
        }
        self.subs.push(Sub {
            response,
            id: id.0..id.1,
            context_domain,
            objects: first_obj..self.objects.len() as u32,
            own: false,
            error: None,
        });
        Ok(())
    }

    fn read_vars(
        &mut self,
        r: &mut Reader<'_>,
        id: (u32, u32),
        n: usize,
    ) -> Result<(), ProtoError> {
        let first = self.vars.len() as u32;
        for _ in 0..n {
            let var = r.u8()?;
            let status = r.u8()?;
            let at = r.position() as u32;
            // Decoding validates the value (and skips any type, compounds included).
            Value::decode(r)?;
            self.vars.push(VarEntry { var, status, at });
        }
        self.objects.push(Obj {
            id,
            vars: (first, self.vars.len() as u32),
        });
        Ok(())
    }

    fn build_index(&mut self) {
        for i in 0..self.subs.len() {
            let key_id = self.str_at(&self.subs[i].id);
            let own = self
                .registry
                .binary_search_by(|(resp, obj)| {
                    (*resp, obj.as_str()).cmp(&(self.subs[i].response, key_id))
                })
                .is_ok();
            self.subs[i].own = own && self.subs[i].error.is_none();
            if self.subs[i].own {
                self.own_index.push(i as u32);
            }
        }
        let mut index = std::mem::take(&mut self.own_index);
        index.sort_by(|&a, &b| self.key(a).cmp(&self.key(b)));
        self.own_index = index;
    }

    fn key(&self, i: u32) -> (u8, &str) {
        let s = &self.subs[i as usize];
        (s.response, self.str_at(&s.id))
    }

    fn str_at(&self, r: &Range<u32>) -> &str {
        let bytes = self
            .buf
            .get(r.start as usize..r.end as usize)
            .unwrap_or(&[]);
        std::str::from_utf8(bytes).unwrap_or("")
    }

    /// Our subscriptions' results, in the order SUMO sent them.
    pub fn iter(&self) -> impl Iterator<Item = SubscriptionView<'_>> {
        self.iter_all().filter(|s| s.sub().own)
    }

    /// Every result in the reply, including other clients' and undecodable ones.
    pub fn iter_all(&self) -> impl Iterator<Item = SubscriptionView<'_>> {
        (0..self.subs.len()).map(move |idx| SubscriptionView { res: self, idx })
    }

    /// The reply bytes the results index into (the step reply payload).
    pub fn raw(&self) -> &[u8] {
        &self.buf
    }

    /// Number of results in the reply (all clients').
    pub fn len(&self) -> usize {
        self.subs.len()
    }

    /// True when the reply carried no results.
    pub fn is_empty(&self) -> bool {
        self.subs.is_empty()
    }

    /// Our result for `(response id, object id)`, e.g. `(RESPONSE_SUBSCRIBE_VEHICLE_VARIABLE, "v0")`.
    pub fn find(&self, response: u8, object: &str) -> Option<SubscriptionView<'_>> {
        let pos = self
            .own_index
            .binary_search_by(|&i| self.key(i).cmp(&(response, object)))
            .ok()?;
        Some(SubscriptionView {
            res: self,
            idx: self.own_index[pos] as usize,
        })
    }
}

fn string_range(r: &mut Reader<'_>) -> Result<(u32, u32), ProtoError> {
    let s = r.string()?;
    let end = r.position() as u32;
    Ok((end - s.len() as u32, end))
}

/// One subscription's result: a variable subscription has one object, a context one many.
#[derive(Debug, Clone, Copy)]
pub struct SubscriptionView<'r> {
    res: &'r SubscriptionResults,
    idx: usize,
}

impl<'r> SubscriptionView<'r> {
    fn sub(&self) -> &'r Sub {
        &self.res.subs[self.idx]
    }
    /// The response command id (`0xe?` variable, `0x9?` context, or an extended-domain id).
    pub fn response(&self) -> u8 {
        self.sub().response
    }
    /// The subscribed object's id (for a simulation-wide context, usually `""`).
    pub fn object_id(&self) -> &'r str {
        self.res.str_at(&self.sub().id)
    }
    /// The context domain (GET id of the domain reported on), for context subscriptions.
    pub fn context_domain(&self) -> Option<u8> {
        self.sub().context_domain
    }
    /// True when this result belongs to one of this client's subscriptions.
    pub fn is_own(&self) -> bool {
        self.sub().own
    }
    /// Why this result could not be decoded (it was skipped by its length).
    pub fn error(&self) -> Option<&'r ProtoError> {
        self.sub().error.as_ref()
    }
    /// The objects reported: one for a variable subscription, all in range for a context one.
    pub fn objects(&self) -> impl ExactSizeIterator<Item = ObjectView<'r>> + 'r {
        let res = self.res;
        let r = self.sub().objects.clone();
        res.objects[r.start as usize..r.end as usize]
            .iter()
            .map(move |o| ObjectView { res, obj: *o })
    }
    /// The single object of a variable subscription.
    pub fn object(&self) -> Option<ObjectView<'r>> {
        self.objects().next()
    }
}

/// The variables reported for one object.
#[derive(Debug, Clone, Copy)]
pub struct ObjectView<'r> {
    res: &'r SubscriptionResults,
    obj: Obj,
}

impl<'r> ObjectView<'r> {
    /// The object's id.
    pub fn id(&self) -> &'r str {
        let (a, b) = self.obj.id;
        self.res.str_at(&(a..b))
    }

    fn entries(&self) -> &'r [VarEntry] {
        &self.res.vars[self.obj.vars.0 as usize..self.obj.vars.1 as usize]
    }

    /// The raw value of `var`: `None` if not reported, `Err(text)` if SUMO reported an error.
    pub fn value(&self, var: u8) -> Option<Result<Value<'r>, VarError>> {
        let e = self.entries().iter().find(|e| e.var == var)?;
        Some(self.decode_entry(e))
    }

    fn decode_entry(&self, e: &VarEntry) -> Result<Value<'r>, VarError> {
        let mut r = Reader::at(&self.res.buf, e.at as usize);
        let v = Value::decode(&mut r).map_err(VarError::Proto)?;
        if e.status != c::RTYPE_OK {
            let text = match v {
                Value::Str(s) => s.to_owned(),
                other => format!("{other:?}"),
            };
            return Err(VarError::Sumo(text));
        }
        Ok(v)
    }

    /// The typed value of `var`.
    pub fn get<T: VarType>(&self, var: Var<T>) -> Result<T::Ref<'r>, VarError> {
        match self.value(var.var) {
            None => Err(VarError::Missing(var.var)),
            Some(v) => T::from_value(v?).map_err(VarError::Proto),
        }
    }

    /// All reported variables in order.
    pub fn iter(&self) -> impl Iterator<Item = (u8, Result<Value<'r>, VarError>)> + 'r {
        let me = *self;
        self.entries()
            .iter()
            .map(move |e| (e.var, me.decode_entry(e)))
    }
}
