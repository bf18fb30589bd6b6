# Shared helpers of the distributed shell tests: source it after setting $tbp, $scratch, $py.
# free_port: a localhost port the kernel just handed out and released.
free_port() { "$py" -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])'; }
# torchrun_2 NAME ARGS...: `tbp ARGS...` on two local torchrun workers, logs under
# $scratch/torchrun_logs/NAME. Debian's torchrun on Python 3.11 needs --redirects/--tee.
torchrun_2() {
  /usr/bin/torchrun --nnodes 1 --nproc_per_node 2 --master_addr 127.0.0.1 --master_port "$(free_port)" \
    --redirects 1 --tee 1 --log_dir "$scratch/torchrun_logs/$1" --no_python "$tbp" "${@:2}"
}
