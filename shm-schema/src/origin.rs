//! Who is on a service, by process: the handshake that starts a run and the rule that only
//! the controller in charge commands the plant (docs/protocol.md, "Handshake").
//!
//! iceoryx2 stamps every sample with its publisher's id, and every port with the node that
//! made it. A process cannot publish under another's id, so a command's node is known from the
//! sample alone. The node's id also carries a process id, but that one the process wrote of
//! itself: one in a pid namespace of its own can take any number there, the controller's
//! included. So the process behind a node is read from what the kernel says instead: the
//! holder of the node's liveness lock (its `.node_monitor` file, which iceoryx2 keeps locked
//! while the node lives), as /proc/locks gives it in this process's pid namespace
//! ([`lock_holder`]). With the process's start time ([`Identity`]), a dead controller's pid
//! taken by another process is not the controller either.

use iceoryx2::identifiers::UniquePublisherId;
use iceoryx2::prelude::PortFactory as _;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory;

type Ipc = ipc::Service;

/// A process id.
pub type Pid = i32;

/// Where this process's nodes keep their liveness locks: the node directory and the file
/// prefix of the rig's iceoryx2 config, `<root><nodes>/<prefix>`, set by the first
/// `Rig::new`.
static NODE_LOCKS: std::sync::OnceLock<Vec<u8>> = std::sync::OnceLock::new();

/// Records the node directory and prefix of `config` for [`lock_holder`].
pub fn remember_node_dir(config: &iceoryx2::config::Config) {
    let _ = NODE_LOCKS.get_or_init(|| {
        let mut dir = config.global.node_dir().to_string().into_bytes();
        if dir.last() != Some(&b'/') {
            dir.push(b'/');
        }
        dir.extend_from_slice(config.global.prefix.to_string().as_bytes());
        dir
    });
}

/// A stack buffer's NUL-terminated path `<dir><decimal id>.node_monitor`; None when it does
/// not fit.
fn monitor_path(dir: &[u8], node: u128, out: &mut [u8; 512]) -> Option<usize> {
    let mut digits = [0u8; 40];
    let mut n = node;
    let mut k = digits.len();
    loop {
        k -= 1;
        digits[k] = b'0' + (n % 10) as u8;
        n /= 10;
        if n == 0 {
            break;
        }
    }
    let suffix = b".node_monitor";
    let len = dir.len() + (digits.len() - k) + suffix.len();
    if len + 1 > out.len() {
        return None;
    }
    out[..dir.len()].copy_from_slice(dir);
    out[dir.len()..dir.len() + digits.len() - k].copy_from_slice(&digits[k..]);
    out[len - suffix.len()..len].copy_from_slice(suffix);
    out[len] = 0;
    Some(len)
}

/// The process (in this process's pid namespace) that holds the liveness lock of node `node`:
/// the kernel's word, which no process can choose. None when the node has no lock (gone, or
/// not a node of this root). Allocates nothing.
pub fn lock_holder(node: u128) -> Option<Pid> {
    let dir = NODE_LOCKS.get()?;
    let mut path = [0u8; 512];
    monitor_path(dir, node, &mut path)?;
    // SAFETY: `path` is NUL-terminated; `st` is written by stat.
    let st = unsafe {
        let mut st: libc::stat = std::mem::zeroed();
        if libc::stat(path.as_ptr().cast(), &mut st) != 0 {
            return None;
        }
        st
    };
    let (major, minor) = (libc::major(st.st_dev), libc::minor(st.st_dev));
    locks_holding(st.st_ino, major, minor)
}

/// The pid /proc/locks gives for a lock held on inode `ino` of device `major:minor` (lines
/// "N: POSIX ADVISORY WRITE PID MAJ:MIN:INODE START END"; waiters, "N: -> ...", are not
/// holders). Read through a stack buffer.
fn locks_holding(ino: u64, major: u32, minor: u32) -> Option<Pid> {
    // SAFETY: a read-only open of a NUL-terminated path; closed below.
    let fd = unsafe { libc::open(c"/proc/locks".as_ptr(), libc::O_RDONLY | libc::O_CLOEXEC) };
    if fd < 0 {
        return None;
    }
    let mut buf = [0u8; 8192];
    let mut line = [0u8; 256];
    let (mut used, mut found) = (0usize, None);
    'read: loop {
        // SAFETY: reads at most the buffer's length into it.
        let n = unsafe { libc::read(fd, buf.as_mut_ptr().cast(), buf.len()) };
        if n <= 0 {
            break;
        }
        for &c in &buf[..n as usize] {
            if c != b'\n' {
                if used < line.len() {
                    line[used] = c;
                    used += 1;
                }
                continue;
            }
            if let Some(pid) = lock_line_holder(&line[..used], ino, major, minor) {
                found = Some(pid);
                break 'read;
            }
            used = 0;
        }
    }
    // SAFETY: fd was opened above.
    unsafe { libc::close(fd) };
    found
}

/// The holder's pid of one /proc/locks line when it is a held lock on `ino` of `major:minor`.
fn lock_line_holder(line: &[u8], ino: u64, major: u32, minor: u32) -> Option<Pid> {
    let text = std::str::from_utf8(line).ok()?;
    let mut f = text.split_ascii_whitespace();
    f.next()?; // "N:"
    let kind = f.next()?;
    if kind == "->" {
        return None;
    }
    let (_mode, _rw, pid, at) = (f.next()?, f.next()?, f.next()?, f.next()?);
    let mut parts = at.split(':');
    let (maj, min, inode) = (parts.next()?, parts.next()?, parts.next()?);
    let same = u32::from_str_radix(maj, 16).ok()? == major
        && u32::from_str_radix(min, 16).ok()? == minor
        && inode.parse::<u64>().ok()? == ino;
    same.then(|| pid.parse().ok()).flatten()
}

/// The fields of /proc/PID/stat after the command name (field 3 on), read into `buf`: the
/// name, field 2, is in parentheses and may hold spaces, so fields are counted after it.
/// None when the process is gone. Allocates nothing.
fn stat_fields(pid: Pid, buf: &mut [u8; 1024]) -> Option<&str> {
    let mut path = [0u8; 32];
    let mut w = std::io::Cursor::new(&mut path[..]);
    std::io::Write::write_fmt(&mut w, format_args!("/proc/{pid}/stat\0")).ok()?;
    // SAFETY: a read-only open of a NUL-terminated path; closed below.
    let fd = unsafe { libc::open(path.as_ptr().cast(), libc::O_RDONLY | libc::O_CLOEXEC) };
    if fd < 0 {
        return None;
    }
    // SAFETY: reads at most the buffer's length into it; fd is closed after.
    let n = unsafe {
        let n = libc::read(fd, buf.as_mut_ptr().cast(), buf.len());
        libc::close(fd);
        n
    };
    if n <= 0 {
        return None;
    }
    let text = std::str::from_utf8(&buf[..n as usize]).ok()?;
    Some(&text[text.rfind(')')? + 1..])
}

/// When process `pid` started (clock ticks since boot, /proc/PID/stat field 22); None when it
/// is gone.
pub fn start_time(pid: Pid) -> Option<u64> {
    let mut buf = [0u8; 1024];
    stat_fields(pid, &mut buf)?.split_ascii_whitespace().nth(19)?.parse().ok()
}

/// A process as the kernel knows it: its pid in this namespace and when it started, so that
/// a pid taken over by another process after the first one ended is not the same identity.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Identity {
    pub pid: Pid,
    pub started: u64,
}

impl Identity {
    /// The live process `pid` (None: gone).
    pub fn of(pid: Pid) -> Option<Self> {
        start_time(pid).map(|started| Self { pid, started })
    }
}

/// The parent of process `pid` (/proc/PID/stat field 4).
fn parent_of(pid: Pid) -> Option<Pid> {
    let mut buf = [0u8; 1024];
    stat_fields(pid, &mut buf)?.split_ascii_whitespace().nth(1)?.parse().ok()
}

/// Whether process `pid` is `ancestor` or one of its descendants (a controller started by a
/// wrapper that does not exec it: a shell script, `timeout`), at most 16 generations down.
pub fn is_or_descends_from(pid: Pid, ancestor: Pid) -> bool {
    let mut p = pid;
    for _ in 0..16 {
        if p == ancestor {
            return true;
        }
        match parent_of(p) {
            Some(q) if q > 1 && q != p => p = q,
            _ => return false,
        }
    }
    false
}

/// The process behind node `id`: the holder of its liveness lock (see the module's doc).
fn node_pid(id: &iceoryx2::identifiers::UniqueNodeId) -> Option<Pid> {
    lock_holder(id.value())
}

/// The processes with a publisher on `service`, one entry per publisher.
pub fn publisher_pids<T: std::fmt::Debug + ZeroCopySend>(
    service: &PortFactory<Ipc, T, ()>,
) -> Vec<Pid> {
    let mut pids = Vec::new();
    service.dynamic_config().list_publishers(|p| {
        pids.extend(node_pid(&p.node_id));
        CallbackProgression::Continue
    });
    pids
}

/// The processes with a subscriber on `service`, one entry per subscriber.
pub fn subscriber_pids<T: std::fmt::Debug + ZeroCopySend>(
    service: &PortFactory<Ipc, T, ()>,
) -> Vec<Pid> {
    let mut pids = Vec::new();
    service.dynamic_config().list_subscribers(|s| {
        pids.extend(node_pid(&s.node_id));
        CallbackProgression::Continue
    });
    pids
}

/// The process behind publisher `id` on `service` (None: it is gone). Allocates nothing.
pub fn pid_of<T: std::fmt::Debug + ZeroCopySend>(
    service: &PortFactory<Ipc, T, ()>,
    id: UniquePublisherId,
) -> Option<Pid> {
    let mut found = None;
    service.dynamic_config().list_publishers(|p| {
        if p.publisher_id == id {
            found = node_pid(&p.node_id);
            return CallbackProgression::Stop;
        }
        CallbackProgression::Continue
    });
    found
}

/// Publishers remembered with their verdict: a run sees a handful, each looked up once.
const SEEN: usize = 8;

/// Which publishers' commands count: those of the controller in charge and of the one it
/// replaced (whose last answers may still be on their way after a handover), each known by
/// its [`Identity`]. Each publisher is looked up once; after that a command costs a few
/// comparisons and no allocation.
#[derive(Debug, Clone)]
pub struct Origins {
    controller: Option<Identity>,
    predecessor: Option<Identity>,
    seen: [Option<(UniquePublisherId, Pid, bool)>; SEEN],
    next: usize,
}

/// `pid` as it is now; a process already gone gets a start time no process has, so that
/// nothing is taken for it.
fn identity_now(pid: Pid) -> Identity {
    Identity::of(pid).unwrap_or(Identity { pid, started: u64::MAX })
}

impl Origins {
    /// Commands from `controller` count (None: none yet, see [`Origins::hand_over`]). Its
    /// start time is read now: a later process with its pid is not it.
    pub fn new(controller: Option<Pid>) -> Self {
        Self {
            controller: controller.map(identity_now),
            predecessor: None,
            seen: [None; SEEN],
            next: 0,
        }
    }

    /// The controller in charge.
    pub fn controller(&self) -> Option<Pid> {
        self.controller.map(|c| c.pid)
    }

    /// `successor` takes charge; the controller it replaces still counts for what it sent.
    /// The publishers already known are judged again by their process, so that the
    /// predecessor's last commands, still waiting when it has ended, are known as its.
    pub fn hand_over(&mut self, successor: Pid) {
        if self.controller() != Some(successor) {
            self.predecessor = self.controller;
            self.controller = Some(identity_now(successor));
            let (c, p) = (self.controller.map(|c| c.pid), self.predecessor.map(|p| p.pid));
            // A remembered publisher's pid is its lock holder's when it was first seen.
            for (_, pid, ok) in self.seen.iter_mut().flatten() {
                *ok = Some(*pid) == c || Some(*pid) == p;
            }
        }
    }

    /// Whether process `pid`, as it is now, may command: it is the controller or its
    /// predecessor, pid and start time.
    pub fn counts(&self, pid: Pid) -> bool {
        let now = Identity::of(pid);
        now.is_some() && (now == self.controller || now == self.predecessor)
    }

    /// Whether a command from publisher `id` (on `service`) counts: Ok with its process, or
    /// Err with the process it came from (None: a publisher already gone, which cannot be
    /// looked up and is not remembered, see [`Origins::learn`]).
    pub fn judge<T: std::fmt::Debug + ZeroCopySend>(
        &mut self,
        service: &PortFactory<Ipc, T, ()>,
        id: UniquePublisherId,
    ) -> Result<Pid, Option<Pid>> {
        let (pid, ok) = match self.verdict(id) {
            Some(v) => v,
            None => match pid_of(service, id) {
                Some(pid) => (pid, self.remember(id, pid)),
                None => return Err(None),
            },
        };
        if ok {
            Ok(pid)
        } else {
            Err(Some(pid))
        }
    }

    /// Looks up every publisher on `service` now, so that commands still waiting from one
    /// that has ended since are judged by who sent them (a lockstep run can be over before
    /// its observer drains). Allocates nothing.
    pub fn learn<T: std::fmt::Debug + ZeroCopySend>(&mut self, service: &PortFactory<Ipc, T, ()>) {
        service.dynamic_config().list_publishers(|p| {
            if self.verdict(p.publisher_id).is_none() {
                if let Some(pid) = node_pid(&p.node_id) {
                    self.remember(p.publisher_id, pid);
                }
            }
            CallbackProgression::Continue
        });
    }

    fn verdict(&self, id: UniquePublisherId) -> Option<(Pid, bool)> {
        self.seen.iter().flatten().find(|(p, _, _)| *p == id).map(|(_, pid, ok)| (*pid, *ok))
    }

    fn remember(&mut self, id: UniquePublisherId, pid: Pid) -> bool {
        let ok = self.counts(pid);
        self.seen[self.next] = Some((id, pid, ok));
        self.next = (self.next + 1) % SEEN;
        ok
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Live processes of this test: itself and children that sleep, so that their start
    /// times are real.
    fn sleepers(n: usize) -> Vec<std::process::Child> {
        (0..n).map(|_| std::process::Command::new("sleep").arg("30").spawn().unwrap()).collect()
    }

    #[test]
    fn the_controller_and_its_predecessor_count_and_no_one_else() {
        let mut kids = sleepers(3);
        let [a, b, c] = [0, 1, 2].map(|i| kids[i].id() as Pid);
        let mut o = Origins::new(Some(a));
        assert!(o.counts(a) && !o.counts(b) && !o.counts(c));
        o.hand_over(b);
        assert_eq!(o.controller(), Some(b));
        assert!(o.counts(a) && o.counts(b) && !o.counts(c));
        o.hand_over(c);
        assert!(!o.counts(a) && o.counts(b) && o.counts(c));
        o.hand_over(c);
        assert!(o.counts(b), "a repeated handover keeps the predecessor");
        assert!(!Origins::new(None).counts(std::process::id() as Pid));
        // A process that ended is no one's identity any more.
        kids.iter_mut().for_each(|k| {
            let _ = k.kill();
            let _ = k.wait();
        });
        assert!(!o.counts(c), "a dead controller's pid counts for nothing");
    }

    /// A pid with another start time is another process: what a dead controller's reused pid
    /// would be.
    #[test]
    fn a_child_of_a_wrapper_descends_from_it() {
        let mut sh =
            std::process::Command::new("sh").args(["-c", "sleep 30; true"]).spawn().unwrap();
        let wrapper = sh.id() as Pid;
        let me = std::process::id() as Pid;
        let t0 = std::time::Instant::now();
        let child = loop {
            let kids: Vec<Pid> = std::fs::read_dir("/proc")
                .unwrap()
                .flatten()
                .filter_map(|e| e.file_name().to_str()?.parse().ok())
                .filter(|p| parent_of(*p) == Some(wrapper))
                .collect();
            if let Some(c) = kids.first() {
                break *c;
            }
            assert!(t0.elapsed().as_secs() < 10, "sh never started its child");
            std::thread::sleep(std::time::Duration::from_millis(10));
        };
        assert!(is_or_descends_from(child, wrapper) && is_or_descends_from(child, me));
        assert!(is_or_descends_from(wrapper, wrapper));
        assert!(!is_or_descends_from(me, wrapper), "a parent does not descend from its child");
        let _ = sh.kill();
        let _ = sh.wait();
    }

    #[test]
    fn an_identity_is_the_pid_and_its_start_time() {
        let me = std::process::id() as Pid;
        let now = Identity::of(me).unwrap();
        assert!(now.started > 0 && now.pid == me);
        assert_ne!(Some(Identity { started: now.started + 1, ..now }), Identity::of(me));
        assert_eq!(Identity::of(i32::MAX), None);
    }

    /// The kernel's record of a held lock names its holder: a lock this test takes on a file
    /// of its own is found under its own pid, and a line of another inode, or a waiter's, is
    /// not.
    #[test]
    fn the_holder_of_a_lock_is_read_from_proc_locks() {
        use std::os::unix::fs::MetadataExt as _;
        use std::os::unix::io::AsRawFd as _;
        let path = std::env::temp_dir().join(format!("lock{}", std::process::id()));
        let f = std::fs::File::create(&path).unwrap();
        let mut fl: libc::flock = unsafe { std::mem::zeroed() };
        fl.l_type = libc::F_WRLCK as i16;
        fl.l_whence = libc::SEEK_SET as i16;
        // SAFETY: a lock on a file this test owns.
        assert_eq!(unsafe { libc::fcntl(f.as_raw_fd(), libc::F_SETLK, &fl) }, 0);
        let m = std::fs::metadata(&path).unwrap();
        let (major, minor) = (libc::major(m.dev()), libc::minor(m.dev()));
        assert_eq!(locks_holding(m.ino(), major, minor), Some(std::process::id() as Pid));
        assert_eq!(locks_holding(m.ino() + 1_000_000_007, major, minor), None);
        let line =
            format!("7: -> POSIX  ADVISORY  WRITE 99 {major:02x}:{minor:02x}:{} 0 EOF", m.ino());
        assert_eq!(lock_line_holder(line.as_bytes(), m.ino(), major, minor), None);
        let line =
            format!("7: POSIX  ADVISORY  WRITE 99 {major:02x}:{minor:02x}:{} 0 EOF", m.ino());
        assert_eq!(lock_line_holder(line.as_bytes(), m.ino(), major, minor), Some(99));
        drop(f);
        std::fs::remove_file(&path).unwrap();
        let mut out = [0u8; 512];
        let n = monitor_path(b"/r/nodes/iox2_0_", 12345, &mut out).unwrap();
        assert_eq!(&out[..n], b"/r/nodes/iox2_0_12345.node_monitor");
        assert_eq!(out[n], 0);
    }
}
