set terminal png size 900,500 font ',10' noenhanced
set grid
set key outside right top vertical box samplen 2
set output 'numerics-flume-energy-78a995d0e098.png'
set xlabel 'time (s)'
set ylabel 'energy (J)'
set title 'case 78a995d0e098: energies'
plot 'numerics-flume-energy-78a995d0e098.dat' using 1:2 with lines title 'E_K', 'numerics-flume-energy-78a995d0e098.dat' using 1:3 with lines title 'E_P', 'numerics-flume-energy-78a995d0e098.dat' using 1:4 with lines title 'E_D'
set output 'numerics-flume-flow-78a995d0e098.png'
set ylabel 'flow rate (m3/s)'
set title 'case 78a995d0e098: flow rate at each plane'
plot 'numerics-flume-flow-78a995d0e098.dat' index 0 using 1:2 with lines title 'p1', 'numerics-flume-flow-78a995d0e098.dat' index 1 using 1:2 with lines title 'p2'
