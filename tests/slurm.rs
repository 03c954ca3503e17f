//! A real Slurm run of bench/slurm/render-array.sh: a one-node cluster of the test's own on
//! localhost (munged, slurmctld and slurmd as child processes, with their key, configuration,
//! state and spool under a temporary directory), an array job of 4 shards on the CPU device and
//! the dependent merge job, whose image must equal the unsharded render's.
//!
//! Where Slurm or munge is not installed the test skips, saying so; in CI (`CI=true`, which
//! .ci/run sets after .ci/install-deps installs them) it fails instead.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};
use vkmlt::film::Image;

const DAEMONS: [&str; 3] = ["munged", "slurmctld", "slurmd"];
const CLIENTS: [&str; 3] = ["sbatch", "sinfo", "squeue"];

/// A program on PATH or in the system directories Debian puts daemons in.
fn find(program: &str) -> Option<PathBuf> {
    let path = std::env::var("PATH").unwrap_or_default();
    std::env::split_paths(&path)
        .chain(["/usr/sbin", "/sbin", "/usr/bin"].map(PathBuf::from))
        .map(|d| d.join(program))
        .find(|p| p.is_file())
}

/// The cluster's processes, stopped (jobs cancelled first) when it goes out of scope.
struct Cluster {
    dir: PathBuf,
    user: String,
    conf: PathBuf,
    children: Vec<Child>,
}

impl Cluster {
    fn start(dir: &Path) -> Cluster {
        let munge = dir.join("munge");
        for d in ["state", "spool", "munge"] {
            std::fs::create_dir_all(dir.join(d)).unwrap();
        }
        let mut key = vec![0u8; 1024];
        std::io::Read::read_exact(&mut std::fs::File::open("/dev/urandom").unwrap(), &mut key).unwrap();
        std::fs::write(munge.join("key"), key).unwrap();
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(munge.join("key"), std::fs::Permissions::from_mode(0o400)).unwrap();
        std::fs::set_permissions(&munge, std::fs::Permissions::from_mode(0o700)).unwrap();
        let user =
            String::from_utf8(Command::new("id").arg("-un").output().unwrap().stdout).unwrap().trim().to_string();
        let host =
            String::from_utf8(Command::new("hostname").arg("-s").output().unwrap().stdout).unwrap().trim().to_string();
        let port = || std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
        let (ctl_port, node_port) = (port(), port());
        let d = dir.display();
        let conf = dir.join("slurm.conf");
        std::fs::write(
            &conf,
            format!(
                "ClusterName=vkmlttest\nSlurmctldHost={host}(127.0.0.1)\nSlurmctldPort={ctl_port}\nSlurmdPort={node_port}\n\
                 AuthType=auth/munge\nCredType=cred/munge\nAuthInfo=socket={d}/munge/sock\n\
                 SlurmUser={user}\nSlurmdUser={user}\nStateSaveLocation={d}/state\nSlurmdSpoolDir={d}/spool\n\
                 SlurmctldPidFile={d}/slurmctld.pid\nSlurmdPidFile={d}/slurmd.pid\n\
                 SlurmctldLogFile={d}/slurmctld.log\nSlurmdLogFile={d}/slurmd.log\n\
                 ProctrackType=proctrack/linuxproc\nTaskPlugin=task/none\nMpiDefault=none\n\
                 SelectType=select/cons_tres\nSelectTypeParameters=CR_CPU\nReturnToService=2\n\
                 JobAcctGatherType=jobacct_gather/none\nAccountingStorageType=accounting_storage/none\n\
                 NodeName=vkmltnode NodeAddr=127.0.0.1 CPUs=2 State=UNKNOWN\n\
                 PartitionName=test Nodes=ALL Default=YES MaxTime=INFINITE State=UP\n"
            ),
        )
        .unwrap();
        let mut cluster =
            Cluster { dir: dir.to_path_buf(), user: user.clone(), conf: conf.clone(), children: Vec::new() };
        let spawn = |cluster: &mut Cluster, program: &str, args: &[String]| {
            let log = std::fs::File::create(dir.join(format!("{program}.out"))).unwrap();
            let child = Command::new(find(program).unwrap())
                .args(args)
                .env("SLURM_CONF", &conf)
                .stdout(log.try_clone().unwrap())
                .stderr(log)
                .spawn()
                .unwrap();
            cluster.children.push(child);
        };
        let m = munge.display();
        let munged = [
            "--foreground".to_string(),
            "--force".into(),
            format!("--key-file={m}/key"),
            format!("--socket={m}/sock"),
            format!("--pid-file={m}/pid"),
            format!("--log-file={m}/log"),
            format!("--seed-file={m}/seed"),
        ];
        spawn(&mut cluster, "munged", &munged);
        cluster.wait_for("munge's socket", || munge.join("sock").exists());
        let conf_arg = conf.display().to_string();
        spawn(&mut cluster, "slurmctld", &["-D".into(), "-f".into(), conf_arg.clone()]);
        spawn(&mut cluster, "slurmd", &["-D".into(), "-N".into(), "vkmltnode".into(), "-f".into(), conf_arg]);
        cluster.wait_for("the node to be idle", || cluster.run("sinfo", &["-h", "-o", "%t"]).trim() == "idle");
        cluster
    }

    /// A client command's stdout ("" where it fails).
    fn run(&self, program: &str, args: &[&str]) -> String {
        let out = Command::new(find(program).unwrap()).args(args).env("SLURM_CONF", &self.conf).output().unwrap();
        String::from_utf8_lossy(&out.stdout).into_owned()
    }

    fn logs(&self) -> String {
        let mut text = String::new();
        for entry in std::fs::read_dir(&self.dir).unwrap().flatten() {
            let p = entry.path();
            if p.extension().is_some_and(|e| e == "out" || e == "log") {
                text += &format!("--- {}\n{}\n", p.display(), std::fs::read_to_string(&p).unwrap_or_default());
            }
        }
        text
    }

    fn wait_for(&self, what: &str, ready: impl Fn() -> bool) {
        let start = Instant::now();
        while !ready() {
            assert!(start.elapsed() < Duration::from_secs(60), "timed out waiting for {what}:\n{}", self.logs());
            std::thread::sleep(Duration::from_millis(200));
        }
    }
}

impl Drop for Cluster {
    fn drop(&mut self) {
        let _ = Command::new(find("scancel").unwrap_or("scancel".into()))
            .args(["--full", "--quiet", "--user", &self.user])
            .env("SLURM_CONF", &self.conf)
            .stderr(Stdio::null())
            .status();
        // slurmd, slurmctld, then munged, each asked to stop, then waited for.
        for child in self.children.iter_mut().rev() {
            let _ = Command::new("kill").arg(child.id().to_string()).status();
        }
        let start = Instant::now();
        for child in self.children.iter_mut().rev() {
            while child.try_wait().ok().flatten().is_none() && start.elapsed() < Duration::from_secs(10) {
                std::thread::sleep(Duration::from_millis(100));
            }
            let _ = child.kill();
            let _ = child.wait();
        }
    }
}

#[test]
fn a_slurm_array_job_renders_shards_that_merge_into_the_unsharded_image() {
    let missing: Vec<&str> = DAEMONS.iter().chain(&CLIENTS).filter(|p| find(p).is_none()).cloned().collect();
    if !missing.is_empty() {
        let message =
            format!("Slurm or munge is not installed (missing {}): .ci/install-deps installs them", missing.join(", "));
        assert!(std::env::var("CI").map_or(true, |v| v != "true"), "{message}");
        eprintln!("skipping the Slurm test: {message}");
        return;
    }
    let start = Instant::now();
    let dir = common::temp_dir("slurm");
    let cluster = Cluster::start(&dir.join("cluster"));
    let scene = common::repo_path("scenes/cornell-box.gltf");
    let render = ["--spp", "8", "--width", "16", "--height", "16"];
    let out = dir.join("out");
    let submit = Command::new(common::repo_path("bench/slurm/render-array.sh"))
        .args([Path::new("4").as_os_str(), out.as_os_str(), scene.as_os_str()])
        .args(render)
        .env("SLURM_CONF", &cluster.conf)
        .env("VKMLT", env!("CARGO_BIN_EXE_vkmlt"))
        .env("VKMLT_GPUS_PER_TASK", "0")
        .output()
        .unwrap();
    let said = String::from_utf8_lossy(&submit.stdout).into_owned() + &String::from_utf8_lossy(&submit.stderr);
    assert!(submit.status.success(), "submitting failed: {said}\n{}", cluster.logs());
    let jobs = std::fs::read_to_string(out.join("jobs")).unwrap();
    let merge_job = jobs.lines().find_map(|l| l.strip_prefix("merge ")).unwrap().to_string();
    // The merge job leaves the queue once it has run (after all four shards).
    let wait = Instant::now();
    while !cluster.run("squeue", &["-h", "-o", "%i"]).trim().is_empty() {
        let logs = || {
            let mut text = cluster.logs();
            for f in std::fs::read_dir(&out).unwrap().flatten() {
                text +=
                    &format!("--- {}\n{}\n", f.path().display(), std::fs::read_to_string(f.path()).unwrap_or_default());
            }
            text
        };
        assert!(wait.elapsed() < Duration::from_secs(240), "the jobs did not finish in 240 s:\n{}", logs());
        std::thread::sleep(Duration::from_millis(500));
    }
    let merge_log = std::fs::read_to_string(out.join("merge.log")).unwrap_or_default();
    assert!(merge_log.contains("merged 4 of 4 shards of a pt render"), "merge job {merge_job}: {merge_log}");
    for i in 0..4 {
        let log = std::fs::read_to_string(out.join(format!("shard-{i}.log"))).unwrap();
        assert!(log.contains(&format!("shard {i}/4: pt 2 spp")), "shard {i}'s log: {log}");
    }
    // The unsharded render of the same 8 samples: equal to the float sums' rounding,
    // (2 * 8 + 2) 2^-24 relative (tests/gpu/shard.rs derives the bound).
    let whole = dir.join("whole.exr");
    let o = Command::new(env!("CARGO_BIN_EXE_vkmlt"))
        .arg("render")
        .args([scene.as_os_str(), Path::new("-o").as_os_str(), whole.as_os_str()])
        .args(render)
        .arg("--quiet")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (merged, whole) = (Image::read_exr(&out.join("merged.exr")).unwrap(), Image::read_exr(&whole).unwrap());
    let bound = 18.0 * f32::EPSILON / 2.0;
    assert!(whole.mean_luminance() > 0.0);
    for (a, b) in merged.pixels.iter().zip(&whole.pixels) {
        for c in 0..3 {
            assert!((a[c] - b[c]).abs() <= bound * b[c], "merged {} vs unsharded {}", a[c], b[c]);
        }
    }
    drop(cluster);
    eprintln!("Slurm run: cluster, 4 shards and the merge in {:.1} s", start.elapsed().as_secs_f64());
}
