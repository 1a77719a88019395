"""The servers ftpf starts: every listening socket of a live view (ftpf run --view: meshcat's web
page and websocket, its command socket) and of a campaign's LocalCluster (scheduler, nannies,
workers, dashboard) is on a loopback address; another address is an explicit option that says
so on stderr, and a bad one is a one-line error before anything starts; a tls:// scheduler is
reached with Dask's TLS settings from its configuration."""

from __future__ import annotations

import asyncio
import re
import shutil
import subprocess
import threading

import pytest

from ftpf.cli import main

psutil = pytest.importorskip("psutil")  # a dependency of dask.distributed
pytest.importorskip("dask.distributed")
pytest.importorskip("meshcat")

from ftpf import viz as V  # noqa: E402
from ftpf.campaign import read_table, runner  # noqa: E402

LOOPBACK = {"127.0.0.1", "::1"}
#: The one line said for a server reachable from the network (the same words for every server).
WARNING = re.compile(r"^warning: (the meshcat server|the Dask dashboard) is reachable from the network at (\S+)"
                     r"( \(on a free port\))?, not only from this machine$")

CAMPAIGN = """
name = "tiny"
base = "paper-a"
seeds = 2
settle = 0.1
post_delay = 0.1

[set]
"simulation.duration" = 0.3
faults = []
"""


def listening() -> set[tuple[str, int, int]]:
    """(address, port, pid) of every TCP socket in LISTEN state of this process and its children."""
    me = psutil.Process()
    found = set()
    for proc in [me, *me.children(recursive=True)]:
        try:
            for conn in proc.net_connections(kind="tcp"):
                if conn.status == psutil.CONN_LISTEN:
                    found.add((conn.laddr.ip, conn.laddr.port, proc.pid))
        except (psutil.NoSuchProcess, psutil.ZombieProcess):
            continue
    return found


def _port(address: str) -> int:
    return int(address.rstrip("/").rsplit(":", 1)[1].split("/")[0])


def _open_a_page(url: str) -> threading.Thread:
    """A websocket client standing in for a browser tab on the viewer's page, for 2 s."""
    import tornado.websocket

    async def page():
        ws = await tornado.websocket.websocket_connect(f"ws://127.0.0.1:{_port(url)}/")
        await asyncio.sleep(2.0)
        ws.close()

    thread = threading.Thread(target=lambda: asyncio.run(page()), daemon=True)
    thread.start()
    return thread


@pytest.fixture(scope="module")
def saved_run(tmp_path_factory):
    from ftpf import load_scenario, simulate

    path = tmp_path_factory.mktemp("runs") / "adp-corrected.npz"
    simulate(load_scenario("paper-b", {"simulation.duration": 0.1})).save(path)
    return path


# ------------------------------------------------------------------ the defaults
@pytest.mark.slow  # about 12 s: a live view and a campaign's Dask cluster started together
def test_a_live_view_and_a_campaign_listen_on_loopback_only(tmp_path, monkeypatch, capsys):
    """ftpf run --view serves a run live; while it still serves, ftpf campaign runs 2 runs on
    2 workers; every listening socket of this process and its children is looked at once the
    view has a page and once the campaign's workers are up (both servers then)."""
    import dask.distributed

    snapshots, wanted = {}, {}
    clusters, real_cluster = [], dask.distributed.LocalCluster

    def recording(**kw):
        clusters.append(real_cluster(**kw))
        return clusters[-1]

    monkeypatch.setattr(dask.distributed, "LocalCluster", recording)
    real_wait = V.wait_for_browser

    def wait_with_a_page(vis):
        page = _open_a_page(vis.url())
        real_wait(vis)
        snapshots["view"] = listening()
        wanted["meshcat web page and websocket"] = _port(vis.url())
        wanted["meshcat command socket (zmq)"] = _port(vis.window.zmq_url)
        page.join(10)

    real_start = runner._Progress.start

    def campaign_started(self):  # the cluster is up and its workers registered
        (cluster,) = clusters
        scheduler = cluster.scheduler
        wanted["scheduler"] = _port(cluster.scheduler_address)
        wanted["dashboard (scheduler HTTP)"] = scheduler.http_server.port
        for i, (address, ws) in enumerate(scheduler.workers.items()):
            wanted[f"worker {i}"] = _port(address)
            wanted[f"nanny {i}"] = _port(ws.nanny)
        snapshots["campaign and view"] = listening()
        real_start(self)

    campaign_codes = []

    def campaign_then_ctrl_c(vis):
        path = tmp_path / "tiny.toml"
        path.write_text(CAMPAIGN)
        campaign_codes.append(main(["campaign", str(path), "--workers", "2", "--out", str(tmp_path / "campaign"),
                                    "-q", "--no-plots"]))
        raise KeyboardInterrupt

    monkeypatch.setattr(V, "wait_for_browser", wait_with_a_page)
    monkeypatch.setattr(runner._Progress, "start", campaign_started)
    monkeypatch.setattr(V, "serve_forever", campaign_then_ctrl_c)
    code = main(["run", "paper-b", "--duration", "0.2", "--view", "--out", str(tmp_path / "run"), "--no-plots", "-q"])
    assert code == 130 and campaign_codes == [0]  # the view stopped by "Ctrl-C" after the campaign
    out, err = capsys.readouterr()
    assert "(this machine only)" in out and "warning" not in err
    assert len(read_table(tmp_path / "campaign" / "table.csv")) == 2
    assert len(wanted) == 8 and set(snapshots) == {"view", "campaign and view"}
    for name, sockets in snapshots.items():
        assert {ip for ip, _, _ in sockets} <= LOOPBACK, (name, sockets)
    ports = {port for _, port, _ in snapshots["campaign and view"]}
    assert {name: port for name, port in wanted.items() if port not in ports} == {}  # every server was seen
    assert {port for _, port, _ in snapshots["view"]} >= {wanted["meshcat web page and websocket"],
                                                            wanted["meshcat command socket (zmq)"]}


# ------------------------------------------------------------------ free ports, and what is said
def _ephemeral_ports() -> range:
    """The ports the system hands out for port 0 (Linux), else skip."""
    try:
        low, high = map(int, open("/proc/sys/net/ipv4/ip_local_port_range").read().split())
    except OSError:
        pytest.skip("no /proc/sys/net/ipv4/ip_local_port_range: not Linux")
    return range(low, high + 1)


def test_the_meshcat_server_takes_free_ports_and_serves_at_its_url():
    """Both sockets on ports the system picks (meshcat's own are the first free ones from 7000
    and 6000, which another user of the machine can guess); two servers at once; the page is at
    the URL said, and the command socket where the Visualizer connected."""
    import urllib.request

    free = _ephemeral_ports()
    first, second = V.start_viewer(), V.start_viewer()
    try:
        ports = [(_port(vis.url()), _port(vis.window.zmq_url)) for vis in (first, second)]
        assert all(web in free and zmq in free for web, zmq in ports), (ports, free)
        assert len({p for pair in ports for p in pair}) == 4
        for vis in (first, second):
            mine = {(ip, port) for ip, port, pid in listening() if pid == vis.window.server_proc.pid}
            assert mine == {("127.0.0.1", _port(vis.url())), ("127.0.0.1", _port(vis.window.zmq_url))}
            with urllib.request.urlopen(vis.url(), timeout=10) as page:
                assert page.status == 200 and b"meshcat" in page.read().lower()
            assert V.browsers(vis) == 0  # the command socket answers
    finally:
        V.stop_viewer(first)
        V.stop_viewer(second)


def test_the_dashboard_link_said_is_where_the_dashboard_listens(tmp_path, monkeypatch, capsys, caplog):
    """--dashboard-address 127.0.0.2:0 (another loopback address): Dask's own link names the
    scheduler's host, 127.0.0.1, where nothing listens on that port; ftpf's line names
    127.0.0.2, which is listening, and Dask's own line ("dashboard at:") is not logged."""
    import logging
    import socket

    try:
        with socket.socket() as s:
            s.bind(("127.0.0.2", 0))
    except OSError:
        pytest.skip("127.0.0.2 is not an address of this machine (not Linux)")
    monkeypatch.setattr(runner, "_has_bokeh", lambda: True)  # the line as it is with bokeh installed
    caplog.set_level(logging.INFO)  # Dask's INFO lines, as ftpf -v shows them
    seen = {}
    real_start = runner._Progress.start

    def campaign_started(self):
        seen["sockets"] = listening()
        real_start(self)

    monkeypatch.setattr(runner._Progress, "start", campaign_started)
    path = tmp_path / "tiny.toml"
    path.write_text(CAMPAIGN)
    assert main(["campaign", str(path), "--workers", "1", "--dashboard-address", "127.0.0.2:0",
                 "--out", str(tmp_path / "c"), "--no-plots"]) == 0
    out, err = capsys.readouterr()
    link = re.search(r"^Dask dashboard: (http://127\.0\.0\.2:(\d+)/status)$", out + err, re.M)
    assert link, out + err
    port = int(link[2])
    listens = {(ip, p) for ip, p, _ in seen["sockets"]}
    assert ("127.0.0.2", port) in listens and ("127.0.0.1", port) not in listens
    logged = [r.getMessage() for r in caplog.records if r.name.startswith("distributed")]
    assert any("Scheduler at:" in m for m in logged), logged  # Dask's INFO lines were there to see
    assert not any("dashboard at:" in m for m in logged), logged
    said = out + err + "\n".join(logged)
    for host, p in re.findall(r"https?://([\w.]+):(\d+)", said):
        assert (host, int(p)) in listens, (host, p)


# ------------------------------------------------------------------ another address, said so
def test_a_non_loopback_host_warns_and_keeps_the_command_socket_local(saved_run, monkeypatch, capsys):
    seen = {}

    def snapshot_then_ctrl_c(vis):
        seen["url"], seen["zmq"], seen["sockets"] = vis.url(), vis.window.zmq_url, listening()
        raise KeyboardInterrupt

    monkeypatch.setattr(V, "wait_for_browser", snapshot_then_ctrl_c)
    assert main(["view", str(saved_run), "--host", "0.0.0.0"]) == 130
    out, err = capsys.readouterr()
    web, zmq = _port(seen["url"]), _port(seen["zmq"])
    warning = err.splitlines()[0]
    assert WARNING.match(warning) and warning.startswith(
        f"warning: the meshcat server is reachable from the network at 0.0.0.0:{web},")
    assert sum(line.startswith("warning:") for line in err.splitlines()) == 1
    assert f"meshcat at http://127.0.0.1:{web}/static/\n" in out and "this machine only" not in out
    mine = {(ip, port) for ip, port, _ in seen["sockets"]}
    assert ("0.0.0.0", web) in mine and ("127.0.0.1", zmq) in mine  # the page on every interface, zmq local
    assert not any(ip not in LOOPBACK and port != web for ip, port in mine)


def test_run_view_and_campaign_warn_in_the_same_words(tmp_path, monkeypatch, capsys):
    import meshcat

    import ftpf.campaign

    window = V.RecordingWindow()
    window.web_url = "http://10.1.2.3:7000/static/"
    hosts = []
    monkeypatch.setattr(V, "start_viewer", lambda open_browser=False, host=None: hosts.append(host)
                        or meshcat.Visualizer(window=window))

    def ctrl_c(*args, **kw):
        raise KeyboardInterrupt

    monkeypatch.setattr(V, "wait_for_browser", ctrl_c)
    # 10.1.2.3 stands for a network address of this machine (nothing listens on it here)
    monkeypatch.setattr("ftpf._net.listen_host", lambda text, option, error: (text, text.startswith("127.")))
    assert main(["run", "paper-b", "--view", "--host", "10.1.2.3", "--out", str(tmp_path / "r"), "-q"]) == 130
    run_err = capsys.readouterr().err.splitlines()
    asked = {}
    monkeypatch.setattr(ftpf.campaign, "run_campaign", lambda *a, **kw: asked.update(kw) or ctrl_c())
    path = tmp_path / "tiny.toml"
    path.write_text(CAMPAIGN)
    for address in ("10.1.2.3:8787", "10.1.2.3"):
        assert main(["campaign", str(path), "--dashboard-address", address, "--out", str(tmp_path / "c")]) == 130
    campaign_err = capsys.readouterr().err.splitlines()
    assert hosts == ["10.1.2.3"] and asked["dashboard_address"] == "10.1.2.3:0"
    assert run_err[0] == ("warning: the meshcat server is reachable from the network at 10.1.2.3:7000, "
                          "not only from this machine")
    assert campaign_err[0] == ("warning: the Dask dashboard is reachable from the network at 10.1.2.3:8787, "
                               "not only from this machine")
    assert campaign_err[2] == ("warning: the Dask dashboard is reachable from the network at 10.1.2.3 "
                               "(on a free port), not only from this machine")
    assert all(WARNING.match(line) for line in (run_err[0], campaign_err[0], campaign_err[2]))
    # a loopback dashboard address (PORT alone is on 127.0.0.1): no warning
    assert main(["campaign", str(path), "--dashboard-address", "8787", "--out", str(tmp_path / "c")]) == 130
    assert asked["dashboard_address"] == "127.0.0.1:8787" and "warning" not in capsys.readouterr().err


def test_the_dashboard_address_goes_to_the_local_cluster_only(monkeypatch):
    import dask.distributed

    made = {}
    monkeypatch.setattr(dask.distributed, "LocalCluster", lambda **kw: made.update(kw) or "cluster")
    monkeypatch.setattr(dask.distributed, "Client", lambda cluster: "client")
    assert runner._client(1, None, "0.0.0.0:8787") == ("client", "cluster")
    assert made["dashboard_address"] == "0.0.0.0:8787" and made["host"] == "127.0.0.1"  # the scheduler stays
    runner._client(1, None)
    assert made["dashboard_address"] == runner.LOCAL_DASHBOARD == "127.0.0.1:0"


# ------------------------------------------------------------------ bad addresses
@pytest.mark.parametrize("words, text", [
    (["view", "RUN", "--host", "bad host!"], "not an IP address or a host name"),
    (["view", "RUN", "--host", "192.0.2.1"], "cannot listen on '192.0.2.1'"),  # TEST-NET-1: not this machine
    (["view", "RUN", "--host", "127.0.0.1", "--html", "x.html"], "--html starts no server"),
    (["run", "paper-b", "--view", "--host", "192.0.2.1"], "cannot listen on '192.0.2.1'"),
    (["run", "paper-b", "--host", "127.0.0.1"], "there is none without --view"),
    (["campaign", "CAMPAIGN", "--dashboard-address", "0.0.0.0:99999"], "is not a number from 0 to 65535"),
    (["campaign", "CAMPAIGN", "--dashboard-address", "[::1]:8787"], "IPv4 address or a host name"),
    (["campaign", "CAMPAIGN", "--dashboard-address", "bad host!:8787"], "not an IP address or a host name"),
    (["campaign", "CAMPAIGN", "--dashboard-address", "127.0.0.1:0", "--scheduler", "tcp://127.0.0.1:9"],
     "a running scheduler serves its own dashboard"),
])
def test_a_bad_address_is_one_line_and_exit_1_before_anything_starts(words, text, saved_run, tmp_path,
                                                                     monkeypatch, capsys):
    import ftpf.campaign
    import ftpf.closed_loop

    path = tmp_path / "tiny.toml"
    path.write_text(CAMPAIGN)
    words = [str(saved_run) if w == "RUN" else str(path) if w == "CAMPAIGN" else w for w in words]
    for module, name in ((V, "start_viewer"), (ftpf.closed_loop, "simulate"), (runner, "_client")):
        monkeypatch.setattr(module, name, lambda *a, _n=name, **k: pytest.fail(f"{_n} was called"))
    monkeypatch.chdir(tmp_path)
    assert main([*words, "--out", str(tmp_path / "o")] if words[0] != "view" else words) == 1
    err = capsys.readouterr().err
    assert err.startswith("error: ") and text in err and ". Hint: " in err, err
    assert err.count("\n") == 1 and "Traceback" not in err and "warning" not in err


# ------------------------------------------------------------------ TLS to a running scheduler
@pytest.fixture(scope="module")
def tls_files(tmp_path_factory):
    """A self-signed certificate (its own CA) and its key, for the scheduler, workers and client."""
    openssl = shutil.which("openssl")
    if openssl is None:
        pytest.skip("openssl is not installed: no certificate for the TLS test")
    folder = tmp_path_factory.mktemp("tls")
    cert, key = folder / "cert.pem", folder / "key.pem"
    subprocess.run([openssl, "req", "-x509", "-newkey", "rsa:2048", "-nodes", "-keyout", str(key), "-out",
                    str(cert), "-subj", "/CN=ftpf-test", "-days", "2"], check=True, capture_output=True, timeout=60)
    return cert, key


@pytest.fixture
def dask_environment():
    """``set(env)``: Dask's configuration read again from the environment variables ``env``
    (not this process's); the real configuration is back after the test."""
    import dask

    yield lambda env: dask.config.refresh(env=env)
    dask.config.refresh()


def test_a_tls_scheduler_with_dask_tls_settings(tls_files, dask_environment, tmp_path, capsys):
    import logging

    from dask.distributed import LocalCluster
    from distributed.security import Security

    cert, key = (str(p) for p in tls_files)
    roles = {f"tls_{role}_{part}": value for role in ("scheduler", "worker", "client") for part, value in
             (("cert", cert), ("key", key))}
    cluster = LocalCluster(n_workers=1, threads_per_worker=1, processes=True, protocol="tls://", host="127.0.0.1",
                           dashboard_address=None, silence_logs=logging.WARNING,
                           security=Security(tls_ca_file=cert, require_encryption=True, **roles))
    try:
        address = cluster.scheduler_address
        assert address.startswith("tls://127.0.0.1:")
        path = tmp_path / "tiny.toml"
        path.write_text(CAMPAIGN)
        words = ["campaign", str(path), "--scheduler", address, "-q", "--no-plots"]
        # no TLS settings: said before connecting, with the variables to set
        dask_environment({})
        assert main([*words, "--out", str(tmp_path / "none")]) == 1
        err = capsys.readouterr().err
        assert "needs Dask's TLS settings" in err and "DASK_DISTRIBUTED__COMM__TLS__CA_FILE" in err
        assert err.count("\n") == 1 and "Traceback" not in err
        dask_environment({"DASK_DISTRIBUTED__COMM__TLS__CA_FILE": str(tmp_path / "missing.pem"),
                          "DASK_DISTRIBUTED__COMM__TLS__CLIENT__CERT": cert})
        assert main([*words, "--out", str(tmp_path / "missing")]) == 1
        assert "missing.pem is not a file" in capsys.readouterr().err
        # encryption required by the configuration: a tcp:// address is refused, in one line
        dask_environment({"DASK_DISTRIBUTED__COMM__REQUIRE_ENCRYPTION": "True"})
        assert main([*words[:3], address.replace("tls://", "tcp://"), *words[4:], "--out", str(tmp_path / "tcp")]) == 1
        err = capsys.readouterr().err
        assert "cannot reach the Dask scheduler (encryption required" in err and "Traceback" not in err
        # the settings as environment variables: the campaign runs over TLS
        dask_environment({"DASK_DISTRIBUTED__COMM__TLS__CA_FILE": cert,
                          "DASK_DISTRIBUTED__COMM__TLS__CLIENT__CERT": cert,
                          "DASK_DISTRIBUTED__COMM__TLS__CLIENT__KEY": key,
                          "DASK_DISTRIBUTED__COMM__REQUIRE_ENCRYPTION": "True"})
        out = tmp_path / "tls"
        assert main([*words, "--out", str(out)]) == 0
        rows = read_table(out / "table.csv")
        assert len(rows) == 2 and {r["status"] for r in rows} == {"ok"}
    finally:
        cluster.close()
