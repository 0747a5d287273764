//! The Monitor's machines by id, in id order (statuses, snapshots and ticks go through
//! them so), with the place of the last one looked up: a feed sends one machine's
//! samples in runs, so the usual lookup of a sample's machine is one comparison of
//! ids, not a search.

use super::machine::MachineState;

/// The machines, sorted by id (`config.machine`), each id once.
#[derive(Debug, Default)]
pub(super) struct Machines {
    list: Vec<MachineState>,
    /// Index of the machine found last (a lookup hint; any value is correct).
    hint: usize,
}

impl Machines {
    /// Where `id` is, or where it would go.
    fn find(&self, id: &str) -> Result<usize, usize> {
        self.list
            .binary_search_by(|m| m.config.machine.as_str().cmp(id))
    }

    /// The machine `id`.
    pub fn get(&self, id: &str) -> Option<&MachineState> {
        self.find(id).ok().map(|i| &self.list[i])
    }

    /// The machine `id`, mutable; tried first where the last lookup found one.
    pub fn get_mut(&mut self, id: &str) -> Option<&mut MachineState> {
        let i = match self.list.get(self.hint) {
            Some(m) if m.config.machine == id => self.hint,
            _ => self.find(id).ok()?,
        };
        self.hint = i;
        Some(&mut self.list[i])
    }

    /// Whether machine `id` is monitored.
    pub fn contains_key(&self, id: &str) -> bool {
        self.find(id).is_ok()
    }

    /// Adds `m` under its id, or replaces the machine of that id (returned).
    pub fn insert(&mut self, m: MachineState) -> Option<MachineState> {
        match self.find(&m.config.machine) {
            Ok(i) => Some(std::mem::replace(&mut self.list[i], m)),
            Err(i) => {
                self.list.insert(i, m);
                None
            }
        }
    }

    /// Takes machine `id` out.
    pub fn remove(&mut self, id: &str) -> Option<MachineState> {
        let i = self.find(id).ok()?;
        Some(self.list.remove(i))
    }

    /// The ids, in order.
    pub fn keys(&self) -> impl Iterator<Item = &str> {
        self.list.iter().map(|m| m.config.machine.as_str())
    }

    /// The machines, in id order.
    pub fn values(&self) -> std::slice::Iter<'_, MachineState> {
        self.list.iter()
    }

    /// The machines, mutable, in id order.
    pub fn values_mut(&mut self) -> std::slice::IterMut<'_, MachineState> {
        self.list.iter_mut()
    }
}
