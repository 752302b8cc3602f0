set terminal png size 900,500 font ',10' noenhanced
set grid
set key outside right top vertical box samplen 2
set output 'numerics-strip-energy-351f26f821a6.png'
set xlabel 'time (s)'
set ylabel 'energy (J)'
set title 'case 351f26f821a6: energies'
plot 'numerics-strip-energy-351f26f821a6.dat' using 1:2 with lines title 'E_K', 'numerics-strip-energy-351f26f821a6.dat' using 1:3 with lines title 'E_P', 'numerics-strip-energy-351f26f821a6.dat' using 1:4 with lines title 'E_D'
set output 'numerics-strip-flow-351f26f821a6.png'
set ylabel 'flow rate (m3/s)'
set title 'case 351f26f821a6: flow rate at each plane'
plot 'numerics-strip-flow-351f26f821a6.dat' index 0 using 1:2 with lines title 'p1', 'numerics-strip-flow-351f26f821a6.dat' index 1 using 1:2 with lines title 'p2'
